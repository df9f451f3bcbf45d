#!/usr/bin/env python3
"""PRM-RL edge validation throughput: the batched ``PolicyRollout`` against a per-edge loop.

    python tools/bench_prm_rl.py [--map scenes/indoor/env2.txt] [--edges 100] [--rollouts 30]
                                 [--seed 0] [--batched-edges 1000] [--office-nodes 1000]
                                 [--skip-build] [--sections loop,ray,lazy]
                                 [--ray-workers 2] [--ray-edges 400]
                                 [--lazy-nodes 350] [--lazy-queries 10] [--lazy-paths 1,3]

Both validate the same candidate edges (pairs of free nodes within 3 m, both directions) with
the same N rollouts, the same shipped policy and the same acceptance rule (one-sided 95 %
Clopper-Pearson bound >= 0.85, an edge stops once it cannot pass):

* batched: :class:`cargo_prm.rollout.PolicyRollout` over :class:`indoor.nav_sim.DiffDriveSim`,
  all rollouts of all edges stepped together, the policy as a plain torch module;
* per-edge loop (the peer): for each edge, for each rollout, the gymnasium env
  ``DiffDriveNavEnv`` stepped one step at a time with stable-baselines3's
  ``model.predict(obs, deterministic=True)`` (the shipped weights loaded into the SB3 model).

Each rollout uses the same per-edge noise key in both, so the verdicts must agree exactly (the
script checks it). Printed: edges/s and rollout steps/s of each, and their ratio, warm against
warm (the batched validator's second call on the same edges with a fresh planner, the peer
after one warm-up edge, both with their planner or env and model built beforehand); the cold
first batched call of the process (numba loading its cached kernels, torch's first operators)
is printed beside it. Then, unless
``--skip-build``, the PRM-RL roadmap build time on the office map (eval-prm's settings).
One torch thread.

Section ``ray``: the same validator on ``--ray-edges`` edges in this process (one core) and
sharded over a local Ray of ``--ray-workers`` workers (:mod:`cargo_prm.sharding`; Ray's start
and the workers' first call timed apart); prints the speed-up, rollout steps per second per
core, checks the verdicts are identical, and extrapolates what a 1,000,000-edge roadmap of such
edges costs on N cores at the measured per-core rate and parallel efficiency.

Section ``lazy``: eager (every candidate validated, then the queries) against lazy validation
(:mod:`cargo_prm.lazy`: geometric roadmap, each query validates only its path's edges) on
``--lazy-queries`` random queries over the same ``--lazy-nodes``-node, 3 m roadmap of the map;
checks both answer every query with the same reliability and time, prints edges validated,
seconds and the speed-up.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.peer_loop import per_edge_loop as loop_edges  # noqa: E402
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


def peer_env(world, policy, config: RLPlannerConfig):
    """The peer's gymnasium env and SB3 model (built once, outside the timed loop, as the
    batched validator's planner is)."""
    from cargo_prm.torch_policy import sb3_model_with
    from indoor.nav_env import DiffDriveNavEnv

    env = DiffDriveNavEnv(maps=[world.raw], robot=robot_for(world), task=ROLLOUT_TASK,
                          handover=config.handover)
    return env, sb3_model_with(policy.actor, policy.meta["algorithm"], env)


def per_edge_loop(world, policy, a, b, config: RLPlannerConfig, planner, peer=None):
    """The peer (:func:`cargo_prm.peer_loop.per_edge_loop`): gymnasium env + SB3 predict, one
    rollout at a time, same keys and rule (``peer``: its (env, model) from :func:`peer_env`,
    built here when None); returns successes per edge and env steps."""
    env, model = peer or peer_env(world, policy, config)
    res = loop_edges(env, model, a, b, config.seed, config.n_rollouts, planner.min_successes())
    return res.wins, res.steps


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
    parser.add_argument("--sections", default="loop,ray,lazy",
                        help="comma-separated sections to run: loop (batched vs per-edge loop, "
                             "office build), ray, lazy (default: all)")
    parser.add_argument("--ray-workers", type=int, default=2)
    parser.add_argument("--ray-edges", type=int, default=400)
    parser.add_argument("--ray-repeats", type=int, default=3,
                        help="time each of 1 process and Ray this many times, alternating, "
                             "and keep the fastest (a shared machine's load varies)")
    parser.add_argument("--lazy-nodes", type=int, default=350)
    parser.add_argument("--lazy-queries", type=int, default=10)
    parser.add_argument("--lazy-paths", default="1,3",
                        help="comma-separated paths validated per lazy round to compare "
                             "(default 1,3)")
    parser.add_argument("--batched-edges", type=int, default=1000,
                        help="also time the batched validator alone on this many edges (its "
                             "large-batch throughput, compared per rollout step)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    world = IndoorWorld.load(args.map)
    policy = load_policy(args.policy)
    config = RLPlannerConfig(n_rollouts=args.rollouts, seed=args.seed)
    sections = set(args.sections.split(","))
    code = bench_loop(args, world, policy, config) if "loop" in sections else 0
    if "ray" in sections and args.ray_workers > 0:
        code = bench_ray(args, world, policy, config) or code
    if "lazy" in sections and args.lazy_queries > 0:
        code = bench_lazy(args, world, policy, config) or code
    return code


def bench_loop(args, world, policy, config) -> int:
    a, b = candidate_edges(world, args.edges, args.seed)
    print(f"map {args.map}, {len(a)} candidate edges, N = {args.rollouts}, policy "
          f"{policy.name} ({policy.meta.get('algorithm')})")

    # cold: the first batched call of the process (numba loads its cached kernels, torch
    # sets up its first operators); then warm: a fresh planner on the same edges, and the
    # peer after one warm-up edge. The ratio compares warm with warm.
    cold = make_rl_planner(world, policy, config)
    t0 = time.perf_counter()
    first = cold.connect(a, b)
    t_cold = time.perf_counter() - t0
    planner = make_rl_planner(world, policy, config)
    t0 = time.perf_counter()
    batched = planner.connect(a, b)
    t_batch = time.perf_counter() - t0
    steps_batch = planner.rollout_steps
    if not (np.array_equal(first.ok, batched.ok) and np.array_equal(first.cost, batched.cost)):
        print("the cold and warm batched runs disagree", file=sys.stderr)
        return 1
    peer = peer_env(world, policy, config)
    wa, wb = (x[:1] for x in candidate_edges(world, 10, args.seed + 2))  # (4 nodes may
    # hold no pair within 3 m: ask for 10 edges, keep one)
    per_edge_loop(world, policy, wa, wb, config, planner, peer)  # warm-up edge, not timed
    t0 = time.perf_counter()
    wins, steps_loop = per_edge_loop(world, policy, a, b, config, planner, peer)
    t_loop = time.perf_counter() - t0
    loop_ok = planner.accept(wins)
    agree = np.array_equal(loop_ok, batched.ok)
    rows = (("batched PolicyRollout", t_batch, steps_batch),
            ("per-edge gym + SB3 predict", t_loop, steps_loop))
    print(f"{'validator':<28} {'seconds':>8} {'edges/s':>9} {'steps':>9} {'steps/s':>10}")
    for name, secs, steps in rows:
        print(f"{name:<28} {secs:>8.2f} {len(a) / secs:>9.1f} {steps:>9d} "
              f"{steps / secs:>10.0f}")
    print(f"batched cold (first call of the process, same edges): {t_cold:.2f} s, "
          f"{t_loop / t_cold:.0f}x the per-edge loop")
    print(f"speed-up (edges/s, warm): {t_loop / t_batch:.0f}x; same verdicts: {agree} "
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


def bench_ray(args, world, policy, config) -> int:
    """One process against a local Ray of ``--ray-workers`` on the same edges."""
    from cargo_prm.sharding import RayExecutor, ShardedPlanner

    a, b = candidate_edges(world, args.ray_edges, args.seed + 2)
    workers = args.ray_workers
    single = make_rl_planner(world, policy, config)
    t0 = time.perf_counter()
    executor = RayExecutor(workers=workers)
    t_start = time.perf_counter() - t0
    t_one = t_many = np.inf
    try:
        wrapped = ShardedPlanner(make_rl_planner(world, policy, config), executor)
        t0 = time.perf_counter()
        wrapped.connect(a[:2 * workers], b[:2 * workers])  # workers start, import torch
        t_warm = time.perf_counter() - t0
        for _ in range(max(1, args.ray_repeats)):  # alternate: both see the same load
            single.rollout_steps = wrapped.rollout_steps = 0
            wrapped.worker_cpu_s = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            one = single.connect(a, b)
            if time.perf_counter() - t0 < t_one:
                t_one, cpu_one = time.perf_counter() - t0, time.process_time() - c0
            t0 = time.perf_counter()
            many = wrapped.connect(a, b)
            if time.perf_counter() - t0 < t_many:
                t_many, cpu_many = time.perf_counter() - t0, wrapped.worker_cpu_s
    finally:
        executor.close()
    same = (np.array_equal(one.ok, many.ok) and np.array_equal(one.cost, many.cost)
            and np.array_equal(one.success_rate, many.success_rate))
    per_core_one = single.rollout_steps / t_one
    per_core_many = wrapped.rollout_steps / t_many / workers
    per_cpu_s = single.rollout_steps / cpu_one  # steps per CPU-second: a core's own rate
    speedup = t_one / t_many
    print(f"== ray: {len(a)} edges (up to 3 m, both directions), N = {config.n_rollouts}, "
          f"fastest of {max(1, args.ray_repeats)}; 1-minute load average after: "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'validator':<28} {'seconds':>8} {'CPU s':>7} {'edges/s':>9} {'steps/s/core':>13}")
    print(f"{'1 process':<28} {t_one:>8.2f} {cpu_one:>7.2f} {len(a) / t_one:>9.1f} "
          f"{per_core_one:>13.0f}")
    print(f"{f'Ray, {workers} workers':<28} {t_many:>8.2f} {cpu_many:>7.2f} "
          f"{len(a) / t_many:>9.1f} {per_core_many:>13.0f}")
    print(f"rollout steps per CPU-second (one core's rate, whatever the load): "
          f"{per_cpu_s:.0f}; the workers ran {cpu_many / t_many:.2f} cores on average")
    print(f"speed-up of {workers} Ray workers over 1 process: {speedup:.2f}x (parallel "
          f"efficiency {speedup / workers:.0%}); Ray start {t_start:.1f} s, first call "
          f"{t_warm:.1f} s (not counted); same verdicts: {same}")
    per_core_edges = len(a) / cpu_one  # edges per CPU-second of one core
    core_hours = 1e6 / per_core_edges / 3600
    # what sharding costs in CPU (Ray's transfers, smaller batches), whatever the load: the
    # efficiency on cores that are free, shards of equal work assumed
    eff = min(1.0, cpu_one / cpu_many)
    cost = ", ".join(f"{n} cores {60 * core_hours / (n * eff):.1f} min" for n in (2, 16, 64, 256))
    print(f"CPU efficiency of sharding (1-process CPU s / workers' CPU s): {eff:.0%}")
    print(f"1,000,000 such edges: {core_hours:.1f} core-hours at {per_core_edges:.1f} edges "
          f"per CPU-second; on free cores at {eff:.0%} efficiency: {cost} (+ Ray's start)")
    if not same:
        print("verdicts differ between 1 process and Ray", file=sys.stderr)
        return 1
    return 0


def bench_lazy(args, world, policy, config) -> int:
    """Eager validation then queries, against lazy validation on the same queries (for each
    ``--lazy-paths`` K: paths whose unjudged edges are validated per round)."""
    from cargo_prm.errors import NoPathError
    from cargo_prm.lazy import LazyRoadmap, QueryStats, lazy_query
    from cargo_prm.query import query
    from cargo_prm.roadmap import Roadmap
    from indoor.rl_cli import edge_estimate

    estimate = edge_estimate(world)
    rng = np.random.default_rng([args.seed, 11])
    starts = sample_free(world.space, world.planner, args.lazy_queries, rng)
    goals = sample_free(world.space, world.planner, args.lazy_queries, rng)
    asked = [(s, g, o) for s, g in zip(starts, goals, strict=True)
             for o in ("reliability", "cost")]
    eager_planner = make_rl_planner(world, policy, config)
    t0 = time.perf_counter()
    eager = Roadmap.build(world.space, eager_planner, args.lazy_nodes, connection_distance=3.0,
                          seed=args.seed)
    t_eager_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    want = []
    for s, g, o in asked:
        try:
            want.append(query(eager, eager_planner, s, g, objective=o))
        except NoPathError:
            want.append(None)
    t_eager_q = time.perf_counter() - t0
    eager_s = t_eager_build + t_eager_q
    found = sum(w is not None for w in want)
    print(f"== lazy: {args.lazy_nodes} nodes, 3 m, {args.lazy_queries} random queries x 2 "
          f"objectives ({found} of {len(asked)} with a path), N = {config.n_rollouts}")
    print(f"eager: {eager.stats['candidates']:,} edges validated, build {t_eager_build:.1f} s "
          f"+ queries {t_eager_q:.1f} s = {eager_s:.1f} s "
          f"({eager_planner.rollout_steps:,} rollout steps)")
    code = 0
    for k in (int(x) for x in args.lazy_paths.split(",")):
        lazy_planner = make_rl_planner(world, policy, config)
        t0 = time.perf_counter()
        lazy = LazyRoadmap.build(world.space, lazy_planner, args.lazy_nodes, estimate=estimate,
                                 connection_distance=3.0, seed=args.seed)
        t_lazy_build = time.perf_counter() - t0
        stats = QueryStats()
        first, agree = None, True
        t0 = time.perf_counter()
        for (s, g, o), w in zip(asked, want, strict=True):
            try:
                got = lazy_query(lazy, lazy_planner, s, g, objective=o, estimate=estimate,
                                 stats=stats, paths_per_round=k)
            except NoPathError:
                got = None
            first = time.perf_counter() - t0 if first is None else first
            if (w is None) != (got is None):
                agree = False
            elif w is not None:
                agree &= bool(np.isclose(w.success_probability, got.success_probability)
                              and np.isclose(w.cost, got.cost))
        t_lazy_q = time.perf_counter() - t0
        lazy_s = t_lazy_build + t_lazy_q
        print(f"lazy, {k} path(s) per round: {lazy.n_validated:,} of {lazy.n_candidates:,} "
              f"candidate edges validated ({lazy.n_validated / max(lazy.n_candidates, 1):.1%}), "
              f"{stats.rounds} rounds, build {t_lazy_build:.2f} s + queries {t_lazy_q:.1f} s "
              f"= {lazy_s:.1f} s ({lazy_planner.rollout_steps:,} rollout steps); first answer "
              f"after {t_lazy_build + first:.1f} s")
        print(f"  speed-up over eager: {eager_s / lazy_s:.1f}x in time, "
              f"{eager_planner.rollout_steps / max(lazy_planner.rollout_steps, 1):.1f}x in "
              f"rollout steps; same reliability and time on every query: {agree}")
        if not agree:
            print("lazy and eager answers differ", file=sys.stderr)
            code = 1
    return code

if __name__ == "__main__":
    raise SystemExit(main())
