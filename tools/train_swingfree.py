#!/usr/bin/env python3
"""Train the swing-free RL policy with stable-baselines3 and export it as a plain torch actor.

    python tools/train_swingfree.py [--algo td3bc|td3|sac] [--steps 200000] [--seed 2]
                                    [--demos 256] [--dagger 4] [--expert-margin 0.4]
                                    [--out urban/policies/swingfree_td3bc]

With no options it reproduces the shipped policy: 256 demonstration flights of the CasADi
tracker (planning within 0.4 of the swing bound, DART action noise), behaviour cloning into the
TD3 actor, 4 DAgger rounds (the policy flies, the tracker labels), the flown transitions into
the replay buffer, then TD3+BC on the live environments (actor frozen for the first 30,000
steps while the critic learns), then two rounds of distilling the swing shield
(:mod:`urban.shield`) into the selected policy: each round it flies 2,048 tasks alone, the
shield labels what it would have flown, the actor regresses onto that; then three rounds of
the same on the whole chained-flight task (``urban.conditions.training_task()``: 1,024 flights
per round, flown inside the chained-flight wrapper of :mod:`urban.chained`, whose settings the
policy's JSON carries), each evaluated on every condition's selection seeds; last, where the
shipped wrapper's pass-through approach shaping (``--pass-short``, ``--pass-keep``: chosen
after training, off in the training flights) is on, the network inside the shipped wrapper on
the same selection seeds (a ``shipped-wrapper`` row of the history). ``--demos 0
--algo sac`` learns from scratch; ``--from-policy STEM`` (development) starts the chained-flight
rounds from a trained policy instead of running the earlier stages.

Trains on the batched ``SwingFreeVecEnv`` (sensor and actuation noise, steady wind), evaluates
the deterministic policy on 200 fixed tasks every ``--eval-every`` steps, keeps the best, and
writes ``<out>.pt`` (state_dict), ``<out>.json`` (model card data: algorithm, command, seed,
hyper-parameters, evaluation history) and ``<out>_curve.png`` / ``<out>_curve.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.atomic import write_text_atomic  # noqa: E402
from urban.swingfree import OBS_DIM, SwingFreeSim, TaskConfig  # noqa: E402

SELECTION_SEED = 12345  # checkpoint selection: in urban.seeds.SELECTION_SEEDS
SHIELD_SEED = 5000  # shield distillation round r flies the tasks of seed SHIELD_SEED + r
CHAINED_SEED = 6000  # chained-flight round r: tasks of seed CHAINED_SEED + 2 r, noise the next


def training_seeds(args: argparse.Namespace) -> list[int]:
    """Every seed a run with ``args`` trains on (environments, demonstrations, DAgger,
    cloning, shield distillation); all lie in ``urban.seeds.TRAINING_SEEDS`` (a test checks)."""
    return ([args.seed, args.seed + 1000]
            + [args.seed + 1001 + r for r in range(args.dagger)]
            + [args.seed + r + 1 for r in range(args.dagger)]
            + [SHIELD_SEED + r for r in range(args.shield_rounds)]
            + [CHAINED_SEED + 2 * r + k for r in range(args.chained_rounds) for k in (0, 1)])



def regress_onto_labels(actor, optimizer, generator, sets, epochs: int,
                        intervention_weight: float) -> None:
    """Fit ``actor`` to the labelled corrections ``sets`` (shield or chained distillation):
    ``epochs`` passes of 256-sample minibatches in ``generator``'s order, squared error
    weighted by 1 + ``intervention_weight`` where the shield intervened; labels clipped to
    +-0.97. Leaves the actor in eval mode."""
    import torch

    obs = torch.as_tensor(np.concatenate([c.obs for c in sets]), dtype=torch.float32)
    label = torch.as_tensor(np.clip(np.concatenate([c.label for c in sets]), -0.97, 0.97),
                            dtype=torch.float32)
    weight = torch.as_tensor(1.0 + intervention_weight * np.concatenate(
        [c.intervened for c in sets]), dtype=torch.float32)
    actor.train()
    for _ in range(epochs):
        order = torch.randperm(len(obs), generator=generator)
        for start in range(0, len(obs), 256):
            idx = order[start:start + 256]
            loss = (weight[idx] * ((actor(obs[idx]) - label[idx]) ** 2).sum(1)).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    actor.eval()

def evaluate(act, n_tasks: int = 200, seed: int = SELECTION_SEED,
             task: TaskConfig | None = None):
    """Fly ``n_tasks`` seeded tasks in one batch; success rate, violations, mean time."""
    task = task or TaskConfig()
    sim = SwingFreeSim(n_tasks, task=task)
    rng = np.random.default_rng(seed)
    obs = sim.reset(np.zeros((n_tasks, 3)), sim.random_goals(n_tasks, rng), rng)
    done = np.zeros(n_tasks, dtype=bool)
    result = np.zeros(n_tasks, dtype=int)  # 1 success, 2 violation, 3 timeout
    t_end = np.zeros(n_tasks)
    while not done.all():
        obs, _, success, violation, truncated = sim.step(act(obs))
        for code, mask in ((1, success), (2, violation), (3, truncated)):
            new = mask & ~done
            result[new] = code
            t_end[new] = sim.t[new]
            done |= new
    return {"success": float(np.mean(result == 1)), "violations": int(np.sum(result == 2)),
            "timeouts": int(np.sum(result == 3)),
            "mean_time": float(np.mean(t_end[result == 1])) if np.any(result == 1) else None}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=("sac", "td3", "td3bc"), default="td3bc",
                        help="td3bc: TD3 with a cloning term (needs --demos)")
    parser.add_argument("--bc-alpha", type=float, default=0.5,
                        help="td3bc: weight of the critic against the cloning term")
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--eval-every", type=int, default=25_000)
    parser.add_argument("--eval-tasks", type=int, default=200,
                        help="selection tasks per evaluation (seed 12345, not the benchmark's)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--hidden", default="256,256", help="hidden layer widths")
    parser.add_argument("--utd", type=float, default=0.25,
                        help="gradient steps per environment step")
    parser.add_argument("--soft-bound-deg", type=float, default=7.0,
                        help="training: swing past this costs w_excess (the bound is 10 deg)")
    parser.add_argument("--w-excess", type=float, default=2.0)
    parser.add_argument("--demos", type=int, default=256,
                        help="CasADi-tracker demonstration flights (0: learn from scratch)")
    parser.add_argument("--demo-noise", type=float, default=0.1,
                        help="executed-action noise of the demonstrations (action units)")
    parser.add_argument("--bc-epochs", type=int, default=30)
    parser.add_argument("--expert-margin", type=float, default=0.4,
                        help="the tracker plans within this fraction of the swing bound")
    parser.add_argument("--expert-descent-acc", type=float, default=None,
                        help="m/s^2: the tracker's plans accelerate downwards at most this much")
    parser.add_argument("--actor-lr-scale", type=float, default=1.0,
                        help="with demos: the actor learns at this fraction of --lr")
    parser.add_argument("--dagger", type=int, default=4,
                        help="DAgger rounds after cloning: the policy flies, the tracker labels")
    parser.add_argument("--freeze-actor", type=int, default=30_000,
                        help="with demos: environment steps the critic learns alone")
    parser.add_argument("--shield-rounds", type=int, default=2,
                        help="after RL: rounds of distilling the swing shield into the policy "
                        "(it flies alone, the shield labels; 0: none)")
    parser.add_argument("--shield-flights", type=int, default=2048)
    parser.add_argument("--shield-weight", type=float, default=20.0,
                        help="extra loss weight of the states where the shield intervened")
    parser.add_argument("--shield-epochs", type=int, default=3)
    parser.add_argument("--shield-lr", type=float, default=1e-4)
    parser.add_argument("--chained-rounds", type=int, default=3,
                        help="after the shield distillation: rounds of it on the whole "
                        "chained-flight task (urban.conditions.training_task), flown through "
                        "the chained-flight wrapper (0: none)")
    parser.add_argument("--chained-flights", type=int, default=1024)
    parser.add_argument("--chained-epochs", type=int, default=3)
    parser.add_argument("--carrot", type=float, default=15.0,
                        help="m: the wrapper shows the network goals at most this far")
    parser.add_argument("--carrot-speed-gain", type=float, default=0.0,
                        help="s: the carrot comes this much closer per m/s towards it")
    parser.add_argument("--pass-lead", type=float, default=0.0,
                        help="a pass-through waypoint is shown this share of its hop farther")
    parser.add_argument("--pass-short", type=float, default=0.9,
                        help="m: the shipped wrapper shows a pass-through waypoint this much "
                        "nearer (urban.chained; chosen after training on selection seeds, so "
                        "the training flights fly without it)")
    parser.add_argument("--pass-keep", type=float, default=0.75,
                        help="... but at least this share of its distance away")
    parser.add_argument("--integral-gain", type=float, default=0.15,
                        help="1/s: the wrapper's integral action near at-rest goals (0: none)")
    parser.add_argument("--band-margin", type=float, default=0.25,
                        help="m: the wrapper's band guard stops this far from a limit")
    parser.add_argument("--condition-tasks", type=int, default=200,
                        help="selection tasks per condition in the chained-flight evaluations")
    parser.add_argument("--from-policy", type=Path, default=None,
                        help="development: skip demonstrations, RL and the first shield "
                        "distillation, start the chained-flight rounds from this policy")
    return parser


def main(argv: list[str] | None = None) -> int:
    import torch
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from urban.policy import TorchPolicy, export_sb3_actor
    from urban.swingfree_env import SwingFreeVecEnv

    parser = build_parser()
    args = parser.parse_args(argv)
    out = args.out or Path(f"urban/policies/swingfree_{args.algo}")
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    hidden = [int(h) for h in args.hidden.split(",")]
    from dataclasses import replace

    train_task = replace(TaskConfig(), terminate_on_success=False, terminate_on_violation=False,
                         time_limit=15.0, soft_bound=np.deg2rad(args.soft_bound_deg),
                         w_excess=args.w_excess)
    env = SwingFreeVecEnv(args.envs, seed=args.seed, task=train_task)
    common = dict(learning_rate=args.lr, buffer_size=1_000_000, batch_size=256,
                  gamma=args.gamma, train_freq=1,
                  gradient_steps=max(1, int(round(args.envs * args.utd))),
                  learning_starts=0 if args.demos else 5_000,
                  policy_kwargs=dict(net_arch=hidden), seed=args.seed, verbose=0, device="cpu")
    freeze_until = args.freeze_actor if args.demos else 0
    actor_scale = args.actor_lr_scale if args.demos else 1.0

    def frozen_actor(base):
        class Frozen(base):
            """Keeps the actor's learning rate at zero for the first ``freeze_until`` steps,
            so that a critic that starts from nothing cannot undo the cloned policy."""

            def _update_learning_rate(self, optimizers) -> None:
                super()._update_learning_rate(optimizers)
                scale = 0.0 if self.num_timesteps < freeze_until else actor_scale
                for group in self.actor.optimizer.param_groups:
                    group["lr"] *= scale
        return Frozen

    if args.algo == "sac":
        extra = {"ent_coef": "auto_0.01"} if args.demos else {}
        model = frozen_actor(SAC)("MlpPolicy", env, tau=0.01, **extra, **common)
    else:
        if args.algo == "td3bc" and not args.demos:
            parser.error("--algo td3bc learns from demonstrations: give --demos N")
        noise = NormalActionNoise(np.zeros(3), (0.1 if args.demos else 0.2) * np.ones(3))
        if args.algo == "td3bc":
            from urban.td3bc import TD3BC

            model = frozen_actor(TD3BC)("MlpPolicy", env, action_noise=noise, tau=0.01,
                                        bc_alpha=args.bc_alpha, **common)
        else:
            model = frozen_actor(TD3)("MlpPolicy", env, action_noise=noise, tau=0.01, **common)
    demo_info = None
    if args.demos and args.from_policy is None:
        from urban.demonstrations import collect_demonstrations

        def demonstrate(seed: int, student=None):
            return collect_demonstrations(args.demos, train_task, seed=seed,
                                          action_noise=args.demo_noise, student=student,
                                          swing_margin=args.expert_margin,
                                          descent_acc_max=args.expert_descent_acc)

        t0 = time.time()
        demos = [demonstrate(args.seed + 1000)]
        bc_loss = clone(model, demos, args.algo, args.bc_epochs, seed=args.seed)
        rounds = []
        for r in range(args.dagger):
            student = TorchPolicy(export_sb3_actor(model, hidden), {}).act
            flown = demonstrate(args.seed + 1001 + r, student)
            demos.append(flown)
            bc_loss = clone(model, demos, args.algo, max(args.bc_epochs // 3, 1),
                            seed=args.seed + r + 1)
            rounds.append({"student_success": flown.success_rate, "loss": bc_loss})
            print(json.dumps({"dagger_round": r + 1, **rounds[-1]}), flush=True)
        seed_replay_buffer(model, demos)
        if args.algo == "td3bc":
            joined = _joined(demos)
            model.set_demonstrations(joined["obs"], joined["label"], seed=args.seed)
        demo_info = {"flights": args.demos, "transitions": sum(d.transitions for d in demos),
                     "expert_success": demos[0].success_rate, "action_noise": args.demo_noise,
                     "bc_epochs": args.bc_epochs, "bc_final_loss": bc_loss,
                     "expert_margin": args.expert_margin, "actor_lr_scale": actor_scale,
                     "expert_descent_acc": args.expert_descent_acc,
                     "bc_alpha": args.bc_alpha if args.algo == "td3bc" else None,
                     "dagger_rounds": rounds,
                     "freeze_actor_steps": freeze_until, "minutes": (time.time() - t0) / 60}
        print(json.dumps({"demonstrations": demo_info}), flush=True)

    history: list[dict] = []
    best = {"score": -np.inf}
    t_start = time.time()

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = args.eval_every
            self.successes: list[float] = []

        def _on_training_start(self) -> None:
            if args.demos:
                self.evaluate_now()  # the cloned policy, before any RL update

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "is_success" in info:
                    self.successes.append(float(info["is_success"]))
            if self.num_timesteps >= self.next_eval:
                self.next_eval += args.eval_every
                self.evaluate_now()
            return True

        def evaluate_now(self) -> None:
            actor = export_sb3_actor(self.model, hidden)
            policy = TorchPolicy(actor, {})
            stats = evaluate(policy.act, n_tasks=args.eval_tasks)
            recent = self.successes[-500:]
            row = {"steps": self.num_timesteps, "minutes": (time.time() - t_start) / 60,
                   "train_success": float(np.mean(recent)) if recent else 0.0, **stats}
            history.append(row)
            print(json.dumps(row), flush=True)
            score = stats["success"] - 0.02 * stats["violations"] - \
                0.001 * (stats["mean_time"] or 100)
            if score > best["score"]:
                best.update(score=score, state=actor.state_dict(), row=row)
            self.save(final=False)  # keep what we have if the run is stopped

    def save(final: bool) -> None:
        """Write the best policy so far, its card data and the learning curve."""
        torch.save(best["state"], out.with_suffix(".pt"))
        command = "python tools/train_swingfree.py " + " ".join(
            argv if argv is not None else sys.argv[1:])
        meta = {"obs_dim": OBS_DIM, "act_dim": 3, "hidden": hidden, "activation": "relu",
                "output": "tanh", "algorithm": args.algo.upper(), "seed": args.seed,
                "chained": (wrapper_config(args, shipped=True).to_dict()
                            if args.chained_rounds else None),
                "steps": args.steps, "trained_steps": history[-1]["steps"], "finished": final,
                "envs": args.envs, "command": command.strip(),
                "hyperparameters": {k: v for k, v in common.items() if k != "policy_kwargs"},
                "training_task": {"soft_bound_deg": args.soft_bound_deg,
                                  "w_excess": args.w_excess, "time_limit_s": 15.0},
                "demonstrations": demo_info,
                "selected": best["row"], "history": history,
                "stable_baselines3": __import__("stable_baselines3").__version__,
                "torch": torch.__version__}
        write_text_atomic(out.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")
        with open(str(out) + "_curve.csv", "w", newline="") as handle:
            fields = list(dict.fromkeys(k for row in history for k in row))
            writer = csv.DictWriter(handle, fieldnames=fields, restval="")
            writer.writeheader()
            writer.writerows(history)
        _plot_curve(history, Path(str(out) + "_curve.png"), args.algo.upper(), args.eval_tasks)

    Evaluate.save = staticmethod(save)
    if args.from_policy is None:
        model.learn(total_timesteps=args.steps, callback=Evaluate())
        if args.shield_rounds:
            distill_shield(best, history, args, hidden)
    else:  # development: start the chained-flight rounds from a trained policy
        best["state"] = torch.load(Path(args.from_policy).with_suffix(".pt"),
                                   map_location="cpu", weights_only=True)
        best["row"] = {"steps": 0, "stage": "from-policy", "policy": str(args.from_policy)}
        history.append(best["row"])
    if args.chained_rounds:
        chained_distill(best, history, args, hidden)
        row = shipped_wrapper_row(best["state"], args, hidden, history[-1]["steps"])
        if row is not None:
            history.append(row)
            print(json.dumps(row), flush=True)
    save(final=True)
    print(f"wrote {out.with_suffix('.pt')} (selected at {best['row']['steps']} steps)")
    return 0


def distill_shield(best: dict, history: list[dict], args, hidden: list[int]) -> None:
    """DAgger with the swing shield as the expert, from the selected RL policy: each round the
    policy flies ``--shield-flights`` noisy tasks alone, the shield labels every state, and the
    actor regresses onto all rounds' labels (squared error, ``--shield-weight`` more where the
    shield intervened, so that the rare states before a violation count). The result replaces
    the selected policy; each round's evaluation joins the history."""
    import torch

    from urban.demonstrations import collect_shield_corrections
    from urban.policy import TorchPolicy, build_actor

    actor = build_actor(OBS_DIM, 3, hidden)
    actor.load_state_dict(best["state"])
    policy = TorchPolicy(actor, {})
    optimizer = torch.optim.Adam(actor.parameters(), lr=args.shield_lr)
    generator = torch.Generator().manual_seed(0)
    sets, steps = [], history[-1]["steps"]
    for r in range(args.shield_rounds):
        t0 = time.time()
        sets.append(collect_shield_corrections(policy, args.shield_flights, TaskConfig(),
                                               seed=SHIELD_SEED + r))
        steps += len(sets[-1].obs)
        regress_onto_labels(actor, optimizer, generator, sets, args.shield_epochs,
                            args.shield_weight)
        stats = evaluate(policy.act, n_tasks=args.eval_tasks)
        row = {"steps": steps, "minutes": (time.time() - t0) / 60, "stage": "shield",
               "train_success": sets[-1].success_rate, **stats,
               "shield_interventions": float(sets[-1].intervened.mean()),
               "flown_violations": sets[-1].violations}
        history.append(row)
        print(json.dumps(row), flush=True)
    best.update(state={k: v.clone() for k, v in actor.state_dict().items()}, row=history[-1])


def wrapper_config(args, shipped: bool = False):
    """The chained-flight wrapper (:mod:`urban.chained`) the run trains with, or (``shipped``)
    ships with: the same but for the pass-through approach shaping (``--pass-short``,
    ``--pass-keep``), which was chosen after the shipped weights were trained and is off in
    the training flights, so that the defaults reproduce those weights."""
    from urban.chained import ChainedConfig

    return ChainedConfig(carrot=args.carrot, carrot_speed_gain=args.carrot_speed_gain,
                         pass_lead=args.pass_lead,
                         pass_short=args.pass_short if shipped else 0.0,
                         pass_keep=args.pass_keep if shipped else 0.0,
                         integral_gain=args.integral_gain, band_margin=args.band_margin)


def shipped_wrapper_row(state: dict, args, hidden: list[int], steps: int) -> dict | None:
    """The trained network inside the wrapper it ships with, evaluated on every condition's
    selection seeds, where that wrapper differs from the training one (None otherwise)."""
    from urban.chained import ChainedFlight
    from urban.policy import TorchPolicy, build_actor

    if wrapper_config(args, shipped=True) == wrapper_config(args):
        return None
    actor = build_actor(OBS_DIM, 3, hidden)
    actor.load_state_dict(state)
    policy = TorchPolicy(actor, {"obs_dim": OBS_DIM},
                         wrapper=ChainedFlight(wrapper_config(args, shipped=True)))
    return {"steps": steps, "stage": "shipped-wrapper",
            "conditions": evaluate_conditions(policy, args.condition_tasks)}


def evaluate_conditions(policy, n_tasks: int, kind: str = "selection") -> dict[str, dict]:
    """``policy`` (its wrapper included, no shield) on ``n_tasks`` tasks of every condition's
    ``kind`` seed (:mod:`urban.seeds`): success, violations (band crossings included),
    time-outs, largest and residual swing (degrees), mean time (s)."""
    from urban.conditions import CONDITIONS, condition_task
    from urban.dynamics import QuadLoadParams
    from urban.evaluation import condition_tasks, fly
    from urban.seeds import condition_seed

    params, out = QuadLoadParams(), {}
    for index, name in enumerate(CONDITIONS):
        task = condition_task(name)
        seed = condition_seed(index, kind)
        row = fly(policy, condition_tasks(n_tasks, task, params, seed), seed + 1, task,
                  params).row(None)
        out[name] = {k: row[k] for k in ("success", "violations", "band_violations",
                                          "timeouts", "max_swing_deg", "residual_swing_deg",
                                          "time_to_goal_s")}
    return out


def chained_distill(best: dict, history: list[dict], args, hidden: list[int]) -> None:
    """Shield distillation on the whole chained-flight task: each round the policy, inside its
    chained-flight wrapper (``wrapper_config``), flies ``--chained-flights`` tasks of
    :func:`urban.conditions.training_task` alone; the swing shield labels what the network
    should have commanded on what the wrapper showed it, and the network regresses onto all
    rounds' labels (weighted as in :func:`distill_shield`). Each round is evaluated on every
    condition's selection seeds (``--condition-tasks`` each); the last round is kept."""
    import torch

    from urban.chained import ChainedFlight
    from urban.conditions import training_task
    from urban.demonstrations import collect_shield_corrections
    from urban.policy import TorchPolicy, build_actor

    actor = build_actor(OBS_DIM, 3, hidden)
    actor.load_state_dict(best["state"])
    policy = TorchPolicy(actor, {"obs_dim": OBS_DIM}, wrapper=ChainedFlight(wrapper_config(args)))
    optimizer = torch.optim.Adam(actor.parameters(), lr=args.shield_lr)
    generator = torch.Generator().manual_seed(1)
    task = training_task()
    sets, steps = [], history[-1]["steps"]
    before = evaluate_conditions(policy, args.condition_tasks)
    history.append({"steps": steps, "stage": "chained", "round": 0, "conditions": before})
    print(json.dumps(history[-1]), flush=True)
    for r in range(args.chained_rounds):
        t0 = time.time()
        sets.append(collect_shield_corrections(policy, args.chained_flights, task,
                                               seed=CHAINED_SEED + 2 * r, full_tasks=True))
        steps += len(sets[-1].obs)
        regress_onto_labels(actor, optimizer, generator, sets, args.chained_epochs,
                            args.shield_weight)
        row = {"steps": steps, "minutes": (time.time() - t0) / 60, "stage": "chained",
               "round": r + 1, "train_success": sets[-1].success_rate,
               "shield_interventions": float(sets[-1].intervened.mean()),
               "flown_violations": sets[-1].violations,
               "conditions": evaluate_conditions(policy, args.condition_tasks)}
        history.append(row)
        print(json.dumps(row), flush=True)
    best.update(state={k: v.clone() for k, v in actor.state_dict().items()}, row=history[-1])


def _joined(demos) -> dict[str, np.ndarray]:
    parts = [d.flat() for d in demos]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def clone(model, demos, algo: str, epochs: int, seed: int, batch: int = 256,
          lr: float = 1e-3) -> float:
    """Behaviour cloning of the expert's labels (all ``demos`` sets) into the SB3 actor (SAC:
    likelihood of the squashed Gaussian; TD3: squared error). Returns the last epoch's mean
    loss."""
    import torch

    data = _joined(demos)
    obs = torch.as_tensor(data["obs"], dtype=torch.float32)
    label = torch.as_tensor(np.clip(data["label"], -0.97, 0.97), dtype=torch.float32)
    actor = model.actor
    optimizer = torch.optim.Adam(actor.parameters(), lr=lr)
    generator = torch.Generator().manual_seed(seed)
    n, last = len(obs), float("nan")
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        losses = []
        for start in range(0, n, batch):
            idx = order[start:start + batch]
            if algo == "sac":
                mean, log_std, kwargs = actor.get_action_dist_params(obs[idx])
                dist = actor.action_dist.proba_distribution(mean, log_std, **kwargs)
                loss = -dist.log_prob(label[idx]).mean()
            else:
                loss = ((actor(obs[idx]) - label[idx]) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        last = float(np.mean(losses))
    if algo != "sac":
        model.actor_target.load_state_dict(actor.state_dict())
    return last


def seed_replay_buffer(model, demos) -> None:
    """The flown (executed) transitions of all ``demos`` sets into the replay buffer."""
    data = _joined(demos)
    n, envs = len(data["obs"]), model.n_envs
    for k in range(0, (n // envs) * envs, envs):
        part = slice(k, k + envs)
        done = data["terminal"][part] | data["truncated"][part]
        infos = [{"TimeLimit.truncated": bool(t)} for t in data["truncated"][part]]
        model.replay_buffer.add(data["obs"][part], data["next_obs"][part],
                                data["executed"][part], data["reward"][part], done, infos)


def _plot_curve(history: list[dict], target: Path, algo: str, tasks: int) -> None:
    from cargo_prm.plotting import pyplot, save_png

    plt = pyplot()
    rows = [h for h in history if "success" in h]
    steps = [h["steps"] for h in rows]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    ax.plot(steps, [h["success"] for h in rows], "-o", label=f"eval success ({tasks} tasks)")
    ax.plot(steps, [h["train_success"] for h in rows], "-", label="training episodes")
    chained = [h for h in history if h.get("stage") == "chained"]
    if chained:
        ax.plot([h["steps"] for h in chained],
                [min(c["success"] for c in h["conditions"].values()) for h in chained], "-^",
                color="tab:red",
                label="chained rounds: worst condition's success (selection)")
    shipped = [h for h in history if h.get("stage") == "shipped-wrapper"]
    if shipped:
        ax.plot([h["steps"] for h in shipped],
                [min(c["success"] for c in h["conditions"].values()) for h in shipped], "*",
                color="tab:purple", ms=10,
                label="shipped wrapper: worst condition's success (selection)")
    shield = [h["steps"] for h in history if h.get("stage") == "shield"]
    if shield:
        ax.axvline(shield[0], color="k", ls=":", lw=0.8, label="shield distillation rounds")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.set_title(f"{algo} swing-free policy: learning curve")
    times = [(h["steps"], h["mean_time"]) for h in rows if h.get("mean_time") is not None]
    lines, labels = ax.get_legend_handles_labels()
    if times:
        right = ax.twinx()
        right.plot(*zip(*times, strict=True), "s--", color="tab:green", ms=4,
                   label="eval mean time to goal")
        right.set_ylabel("mean time to goal [s]")
        more = right.get_legend_handles_labels()
        lines, labels = lines + more[0], labels + more[1]
    ax.legend(lines, labels, loc="lower right")
    save_png(fig, target)


if __name__ == "__main__":
    raise SystemExit(main())
