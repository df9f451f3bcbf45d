#!/usr/bin/env python3
"""Train the indoor diff-drive navigation agent with stable-baselines3 and ship the best.

    python tools/train_diffdrive.py [--algos ddpg,td3,sac] [--steps 400000] [--seed 0]
                                    [--envs 32] [--out indoor/policies]

With no options it reproduces the shipped policy: each algorithm in ``--algos`` (DDPG, the
DDPG+PRM paper's algorithm, and the alternatives) trains from seed ``--seed`` on the batched
``DiffDriveVecEnv`` (64 seeded training maps: rooms, corridors, clutter; random starts and goals
1-10 m apart; actuation and LIDAR noise), one torch thread. Every ``--eval-every`` steps the
deterministic policy flies 200 selection tasks (seed ``SELECTION_SEED`` on 16 training-generator
maps that are neither trained on nor the evaluation maps); each algorithm keeps its best
checkpoint, and the algorithm whose best checkpoint has the highest selection success (ties: the
shorter mean time) ships as ``<out>/diffdrive_<algo>.pt/.json`` with ``_curve.png`` and
``_curve.json``. The others' figures go into the shipped JSON (and the model card). Report
figures come from ``cargo-prm indoor eval-agent`` on the held-out shipped maps, other seeds.

``--task edges`` trains for PRM-RL's edges instead (the agent the indoor PRM-RL roadmap ships
with): hops 0.5-3.5 m (the roadmaps' edges are at most 3 m, plus the handover's 0.5 m), each
episode starting in a :class:`indoor.nav_sim.Handover` state of its hop (up to 0.5 m short of
the start, approaching within 120 degrees of the hop's bearing, moving) with start and goal only
0.05 m clear of obstacles (roadmap nodes may sit next to walls and in doors); selection on the
same task distribution (selection seeds and maps). Its files are ``<out>/diffdrive_edge_<algo>``
and the best ``<out>/diffdrive_edge``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.atomic import write_text_atomic  # noqa: E402
from indoor.agent_eval import SELECTION_MAP_SEEDS, SELECTION_SEED, evaluate_on  # noqa: E402
from indoor.diffdrive import DiffDriveParams, LidarConfig  # noqa: E402
from indoor.nav_sim import DiffDriveSim, Handover, NavTask  # noqa: E402
from indoor.training_maps import training_map  # noqa: E402

HIDDEN = [128, 128]


def hyperparameters(algo: str, args) -> dict:
    """The SB3 settings of one algorithm (recorded in the policy's JSON)."""
    return {"learning_rate": args.lr, "buffer_size": 500_000, "batch_size": 256,
            "gamma": 0.98, "train_freq": 1, "gradient_steps": args.gradient_steps,
            "learning_starts": 5_000, "net_arch": list(HIDDEN),
            "action_noise_sigma": None if algo == "sac" else 0.3}


def make_model(algo: str, env, args):
    from stable_baselines3 import DDPG, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise, VectorizedActionNoise

    h = hyperparameters(algo, args)
    common = dict(learning_rate=h["learning_rate"], buffer_size=h["buffer_size"],
                  batch_size=h["batch_size"], gamma=h["gamma"], train_freq=h["train_freq"],
                  gradient_steps=h["gradient_steps"], learning_starts=h["learning_starts"],
                  seed=args.seed, verbose=0, device="cpu",
                  policy_kwargs=dict(net_arch=list(HIDDEN)))
    if algo == "sac":
        return SAC("MlpPolicy", env, **common)
    sigma = h["action_noise_sigma"]
    noise = VectorizedActionNoise(NormalActionNoise(np.zeros(2), sigma * np.ones(2)),
                                  env.num_envs)
    cls = {"ddpg": DDPG, "td3": TD3}[algo]
    return cls("MlpPolicy", env, action_noise=noise, **common)


EDGE_TASK = {"min_distance": 0.5, "max_distance": 3.5, "margin": 0.05}


def task_settings(task: str) -> dict:
    """Episode distribution of ``--task``: keyword arguments of ``DiffDriveVecEnv``."""
    if task == "edges":
        return {**EDGE_TASK, "handover": Handover()}
    return {}


def selection_eval(act, tasks: int, task: str = "goals") -> dict:
    maps = [training_map(s) for s in SELECTION_MAP_SEEDS]
    t = task_settings(task)
    res = evaluate_on(maps, act, tasks, SELECTION_SEED,
                      lambda m, b: DiffDriveSim(m, b, DiffDriveParams(), LidarConfig(),
                                                NavTask(), t.get("handover")),
                      max_distance=t.get("max_distance", 10.0),
                      clearance=DiffDriveParams().radius + t.get("margin", 0.15),
                      min_distance=t.get("min_distance", 1.0))
    return res.summary()


def train_one(algo: str, args, env_maps) -> dict:
    from stable_baselines3.common.callbacks import BaseCallback

    from cargo_prm.torch_policy import TorchPolicy, export_sb3_actor
    from indoor.nav_env import DiffDriveVecEnv

    env = DiffDriveVecEnv(args.envs, seed=args.seed, maps=env_maps, **task_settings(args.task))
    model = make_model(algo, env, args)
    history: list[dict] = []
    best = {"success": -1.0, "state": None, "step": 0, "eval": None}
    from cargo_prm.progress import Progress

    bar = Progress(interval_s=60.0).task(f"training {algo}", total=args.steps, unit="steps")
    t0 = time.perf_counter()

    def evaluate_now(step: int) -> None:
        actor = export_sb3_actor(model, HIDDEN)
        figures = selection_eval(TorchPolicy(actor, {}).act, args.eval_tasks, args.task)
        recent = env.episodes[-500:]
        row = {"step": step, "wall_s": round(time.perf_counter() - t0, 1),
               "train_return": float(np.mean([e["return"] for e in recent])) if recent else None,
               "train_success": float(np.mean([e["success"] for e in recent])) if recent
               else None, **{f"sel_{k}": v for k, v in figures.items()}}
        history.append(row)
        score = (figures["success"], -(figures["mean_time_s"] or 1e9))
        if best["state"] is None or score > (best["success"], -(best["eval"]["mean_time_s"]
                                                               or 1e9)):
            best.update(success=figures["success"], step=step, eval=figures,
                        state={k: v.clone() for k, v in actor.state_dict().items()})
        print(f"[{algo}] step {step}: selection success {figures['success']:.3f}, "
              f"collisions {figures['collisions']}, time-outs {figures['timeouts']}, "
              f"train success {row['train_success']}", file=sys.stderr, flush=True)

    class Hook(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = args.eval_every
            self.last = 0

        def _on_step(self) -> bool:
            n = self.num_timesteps
            bar.update(n - self.last)
            self.last = n
            if n >= self.next_eval:
                evaluate_now(n)
                self.next_eval += args.eval_every
            return True

    model.learn(total_timesteps=args.steps, callback=Hook())
    bar.close()
    if not history or history[-1]["step"] < model.num_timesteps:
        evaluate_now(model.num_timesteps)
    torch_actor = export_sb3_actor(model, HIDDEN)
    torch_actor.load_state_dict(best["state"])
    return {"algo": algo, "actor": torch_actor, "history": history, "best_step": best["step"],
            "selection": best["eval"], "train_s": time.perf_counter() - t0,
            "hyperparameters": hyperparameters(algo, args)}


def plot_curves(path: Path, results: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cargo_prm.atomic import atomic_write

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for r in results:
        steps = [h["step"] for h in r["history"]]
        axes[0].plot(steps, [h["sel_success"] for h in r["history"]], label=r["algo"].upper())
        axes[1].plot(steps, [h["train_return"] for h in r["history"]], label=r["algo"].upper())
    axes[0].set(xlabel="environment steps", ylabel="selection success (200 tasks)",
                ylim=(0, 1))
    axes[1].set(xlabel="environment steps", ylabel="mean training return (last 500 episodes)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)


def policy_meta(r: dict, args, sim: DiffDriveSim, command: str, candidates: dict) -> dict:
    """The policy's JSON: architecture, robot and sensor, training command, seeds, figures."""
    lidar = LidarConfig()
    return {
        "robot": "indoor-diffdrive", "obs_dim": sim.obs_dim, "act_dim": 2,
        "hidden": HIDDEN, "activation": "relu", "output": "tanh",
        "algorithm": r["algo"].upper(), "seed": args.seed, "steps": args.steps,
        "envs": args.envs, "command": command.strip(), "best_step": r["best_step"],
        "selection": {"seed": SELECTION_SEED, "map_seeds": [SELECTION_MAP_SEEDS.start,
                                                            SELECTION_MAP_SEEDS.stop - 1],
                      "tasks": args.eval_tasks, **r["selection"]},
        "robot_params": asdict(DiffDriveParams()),
        "lidar": {"angles": list(lidar.angles), "max_range": lidar.max_range,
                  "noise": lidar.noise},
        "task": asdict(NavTask()),
        "episodes": args.task,
        "episode_settings": {k: (asdict(v) if hasattr(v, "__dataclass_fields__") else v)
                             for k, v in task_settings(args.task).items()},
        "training_maps": "indoor.training_maps.training_map seeds 0-63 (32 m x 32 m, 0.2 m)",
        "hyperparameters": r["hyperparameters"],
        "train_s": round(r["train_s"], 1),
        "torch_threads": 1,
        "candidates": candidates,
        "observation": ["min(d,10)/10", "cos(beta)", "sin(beta)", "v_prev/v_max",
                        "omega_prev/omega_max", "ranges/max_range..."],
        "action": ["(a0+1)/2*v_max = v (m/s)", "a1*omega_max = omega (rad/s)"],
    }


def save_policy(stem: Path, actor, meta: dict) -> None:
    import io

    import torch

    from cargo_prm.atomic import write_bytes_atomic

    buf = io.BytesIO()
    torch.save(actor.state_dict(), buf)
    write_bytes_atomic(stem.with_suffix(".pt"), buf.getvalue())
    write_text_atomic(stem.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="ddpg,td3,sac")
    parser.add_argument("--steps", type=int, default=400_000, help="steps per algorithm")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--gradient-steps", type=int, default=8,
                        help="gradient steps per batched step of all --envs robots")
    parser.add_argument("--eval-every", type=int, default=25_000)
    parser.add_argument("--eval-tasks", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("indoor/policies"))
    parser.add_argument("--task", choices=("goals", "edges"), default="goals",
                        help="goals: 1-10 m tasks from rest (diffdrive_nav); edges: PRM-RL's "
                             "0.5-3.5 m hops from handover states (diffdrive_edge)")
    args = parser.parse_args(argv)
    algos = [a.strip().lower() for a in args.algos.split(",") if a.strip()]
    bad = [a for a in algos if a not in ("ddpg", "td3", "sac")]
    if bad or not algos:
        parser.error(f"--algos takes ddpg, td3, sac; got {args.algos}")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"cannot create {args.out}: {exc.strerror}")
    if not os.access(args.out, os.W_OK):
        parser.error(f"cannot write to {args.out}: choose a writable --out folder")
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    from indoor.nav_env import default_training_maps

    env_maps = default_training_maps()
    command = "python tools/train_diffdrive.py " + " ".join(argv if argv is not None
                                                           else sys.argv[1:])
    results = [train_one(a, args, env_maps) for a in algos]
    best = max(results, key=lambda r: (r["selection"]["success"],
                                       -(r["selection"]["mean_time_s"] or 1e9)))
    sim = DiffDriveSim([env_maps[0]], 1)
    candidates = {r["algo"]: {"selection": r["selection"], "best_step": r["best_step"],
                              "train_s": round(r["train_s"], 1)} for r in results}
    prefix = "diffdrive_edge" if args.task == "edges" else "diffdrive"
    for r in results:  # every candidate ships (small); the best also as diffdrive_nav
        meta = policy_meta(r, args, sim, command, candidates)
        save_policy(args.out / f"{prefix}_{r['algo']}", r["actor"], meta)
    stem = args.out / ("diffdrive_edge" if args.task == "edges" else "diffdrive_nav")
    save_policy(stem, best["actor"], {**policy_meta(best, args, sim, command, candidates),
                                      "shipped_as_best": True})
    write_text_atomic(Path(f"{stem}_curve.json"),
                      json.dumps({r["algo"]: r["history"] for r in results}, indent=1) + "\n")
    plot_curves(Path(f"{stem}_curve.png"), results)
    for r in results:
        print(f"{r['algo']}: best selection success {r['selection']['success']:.3f} at step "
              f"{r['best_step']} ({r['train_s']:.0f} s)")
    print(f"shipped {stem}.pt ({best['algo']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
