#!/usr/bin/env python3
"""PRM-RL edge validation throughput: the batched ``PolicyRollout`` against a per-edge loop.

    python tools/bench_prm_rl.py [--map scenes/indoor/env2.txt] [--edges 100] [--rollouts 30]
                                 [--seed 0] [--batched-edges 1000] [--office-nodes 1000]
                                 [--skip-build]

Both validate the same candidate edges (pairs of free nodes within 3 m, both directions) with
the same N rollouts, the same shipped policy and the same acceptance rule (one-sided 95 %
Clopper-Pearson bound >= 0.85, an edge stops once it cannot pass):

* batched: :class:`cargo_prm.rollout.PolicyRollout` over :class:`indoor.nav_sim.DiffDriveSim`,
  all rollouts of all edges stepped together, the policy as a plain torch module;
* per-edge loop (the peer): for each edge, for each rollout, the gymnasium env
  ``DiffDriveNavEnv`` stepped one step at a time with stable-baselines3's
  ``model.predict(obs, deterministic=True)`` (the shipped weights loaded into the SB3 model).

Each rollout uses the same per-edge noise key in both, so the verdicts must agree exactly (the
script checks it). Printed: edges/s and rollout steps/s of each, and their ratio. Then, unless
``--skip-build``, the PRM-RL roadmap build time on the office map (eval-prm's settings).
One torch thread.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.keyed_noise import edge_keys  # noqa: E402
from cargo_prm.resources import scenes_dir  # noqa: E402
from cargo_prm.roadmap import sample_free  # noqa: E402
from indoor.prm_rl import (  # noqa: E402
    ROLLOUT_TASK,
    RLPlannerConfig,
    load_policy,
    make_rl_planner,
    robot_for,
)
from indoor.world import IndoorWorld  # noqa: E402


def candidate_edges(world: IndoorWorld, n_edges: int, seed: int, radius: float = 3.0):
    """``n_edges`` directed pairs of free nodes closer than ``radius`` (m)."""
    rng = np.random.default_rng(seed)
    nodes = sample_free(world.space, world.planner, 4 * n_edges, rng)
    a, b = [], []
    for i in range(len(nodes)):
        d = np.linalg.norm(nodes - nodes[i], axis=1)
        j = np.flatnonzero((d > 0.5) & (d < radius))
        if j.size:
            k = int(rng.choice(j))
            a += [nodes[i], nodes[k]]
            b += [nodes[k], nodes[i]]
        if len(a) >= n_edges:
            break
    return np.asarray(a[:n_edges]), np.asarray(b[:n_edges])


def sb3_model(policy, env):
    from stable_baselines3 import DDPG, SAC, TD3

    from cargo_prm.torch_policy import import_into_sb3

    cls = {"DDPG": DDPG, "TD3": TD3, "SAC": SAC}[policy.meta["algorithm"]]
    model = cls("MlpPolicy", env, buffer_size=1, learning_starts=0, device="cpu",
                policy_kwargs=dict(net_arch=list(policy.meta["hidden"])))
    import_into_sb3(model, policy.actor)
    return model


def per_edge_loop(world, policy, a, b, config: RLPlannerConfig, planner):
    """The peer: gymnasium env + SB3 predict, one rollout at a time, same keys and rule."""
    from indoor.nav_env import DiffDriveNavEnv

    env = DiffDriveNavEnv(maps=[world.raw], robot=robot_for(world), task=ROLLOUT_TASK,
                          handover=config.handover)
    model = sb3_model(policy, env)
    n, need = config.n_rollouts, planner.min_successes()
    wins = np.zeros(len(a), dtype=np.int64)
    steps = 0
    for i in range(len(a)):
        keys = edge_keys(config.seed, a[i:i + 1], b[i:i + 1], n)
        fails = 0
        for r in range(n):
            obs, _ = env.reset(options={"start": a[i], "goal": b[i], "key": int(keys[r])})
            while True:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                steps += 1
                if terminated or truncated:
                    break
            if info["is_success"]:
                wins[i] += 1
            else:
                fails += 1
                if fails > n - need:
                    break
    return wins, steps


def main(argv: list[str] | None = None) -> int:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", type=Path, default=scenes_dir() / "indoor/env2.txt")
    parser.add_argument("--edges", type=int, default=100)
    parser.add_argument("--rollouts", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--policy", type=Path)
    parser.add_argument("--office-nodes", type=int, default=1000)
    parser.add_argument("--skip-build", action="store_true")
    parser.add_argument("--batched-edges", type=int, default=1000,
                        help="also time the batched validator alone on this many edges (its "
                             "large-batch throughput, compared per rollout step)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    world = IndoorWorld.load(args.map)
    policy = load_policy(args.policy)
    config = RLPlannerConfig(n_rollouts=args.rollouts, seed=args.seed)
    a, b = candidate_edges(world, args.edges, args.seed)
    print(f"map {args.map}, {len(a)} candidate edges, N = {args.rollouts}, policy "
          f"{policy.name} ({policy.meta.get('algorithm')})")

    planner = make_rl_planner(world, policy, config)
    t0 = time.perf_counter()
    batched = planner.connect(a, b)
    t_batch = time.perf_counter() - t0
    steps_batch = planner.rollout_steps
    t0 = time.perf_counter()
    wins, steps_loop = per_edge_loop(world, policy, a, b, config, planner)
    t_loop = time.perf_counter() - t0
    loop_ok = planner.accept(wins)
    agree = np.array_equal(loop_ok, batched.ok)
    rows = (("batched PolicyRollout", t_batch, steps_batch),
            ("per-edge gym + SB3 predict", t_loop, steps_loop))
    print(f"{'validator':<28} {'seconds':>8} {'edges/s':>9} {'steps':>9} {'steps/s':>10}")
    for name, secs, steps in rows:
        print(f"{name:<28} {secs:>8.2f} {len(a) / secs:>9.1f} {steps:>9d} "
              f"{steps / secs:>10.0f}")
    print(f"speed-up (edges/s): {t_loop / t_batch:.0f}x; same verdicts: {agree} "
          f"({int(batched.ok.sum())} of {len(a)} edges kept)")
    if not agree:
        print("verdicts differ: the batched and per-edge validators disagree", file=sys.stderr)
        return 1
    if args.batched_edges > len(a):
        big_a, big_b = candidate_edges(world, args.batched_edges, args.seed + 1)
        big = make_rl_planner(world, policy, config)
        t0 = time.perf_counter()
        res = big.connect(big_a, big_b)
        secs = time.perf_counter() - t0
        rate = big.rollout_steps / secs
        print(f"batched alone on {len(big_a)} edges: {secs:.2f} s, {len(big_a) / secs:.1f} "
              f"edges/s, {rate:.0f} steps/s ({int(res.ok.sum())} kept); per rollout step "
              f"{rate / (steps_loop / t_loop):.0f}x the per-edge loop above")
        from cargo_prm.roadmap import Roadmap
        from indoor.evaluation import OFFICE_ROADMAP

        office = IndoorWorld.load(scenes_dir() / "indoor/office.yaml")
        rl = make_rl_planner(office, policy, config)
        t0 = time.perf_counter()
        rm = Roadmap.build(office.space, rl, args.office_nodes,
                           connection_distance=OFFICE_ROADMAP[1], seed=args.seed)
        secs = time.perf_counter() - t0
        print(f"office PRM-RL roadmap: {rm.n_nodes} nodes, {rm.n_edges} of "
              f"{rm.stats['candidates']} directed candidate edges kept, build {secs:.1f} s "
              f"({rl.rollout_steps / secs:.0f} rollout steps/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
