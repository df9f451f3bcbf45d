#!/usr/bin/env python3
"""Urban PRM-RL edge validation speed, and torch's small-batch thread oversubscription.

    python tools/bench_urban_rollouts.py [--edges 100] [--rollouts 20] [--seed 0]
                                         [--agents net,shield] [--skip-threads]

1. Edges: ``--edges`` candidate edges of 4-15 m in the shipped downtown scene (a free node,
   then a free end point at a random direction, mostly horizontal, and distance; seed
   ``--seed``), each validated by ``--rollouts`` rollouts with :class:`urban.prm_rl.UrbanRollout`
   (the rollout conditions' wind, gusts and noise, hand-over starts, pass-through arrivals,
   every state's swept whole vehicle checked against the scene). For each agent (``net``: the
   network alone, ``shield``: behind its swing shield) it prints seconds, edges/s, rollout
   steps and steps/s, the edges kept, and the scene check's share: seconds, microseconds per
   checked state, and the share of states that needed FCL. The hand-over pool (flown once per
   planner) is timed apart. Torch runs on one thread here, as the command line sets it.
2. Threads: the policy's forward pass (``TorchPolicy.act``) at batch sizes 1, 20, 400 and 4000,
   timed with torch's default thread count and with one thread, alone and while one busy
   process of this script spins on the other core (the contention of a shared 2-core machine).
   Then the same edge validation with the network alone at the default thread count, for the
   ratio the fix buys end to end.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from urban.prm_rl import RLPlannerConfig, UrbanRollout, load_agent  # noqa: E402
from urban.world import UrbanWorld  # noqa: E402


def candidate_edges(world, n: int, seed: int, lo: float = 4.0, hi: float = 15.0):
    """``n`` edges a -> b of ``lo``-``hi`` m with both ends free (scene ENU, m)."""
    rng = np.random.default_rng(seed)
    a_all, b_all = np.empty((0, 3)), np.empty((0, 3))
    while len(a_all) < n:
        a = world.space.sample(4 * n, rng)
        d = rng.normal(size=a.shape)
        d[:, 2] *= 0.2
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        b = a + d * rng.uniform(lo, hi, (len(a), 1))
        ok = world.checker.points_free(a) & world.checker.points_free(b) \
            & world.space.contains(b)
        a_all, b_all = np.concatenate([a_all, a[ok]]), np.concatenate([b_all, b[ok]])
    return a_all[:n], b_all[:n]


def validate(world, agent, a, b, rollouts: int, seed: int) -> dict:
    planner = UrbanRollout(world, agent, RLPlannerConfig(n_rollouts=rollouts, seed=seed))
    t0 = time.perf_counter()
    planner.pool  # noqa: B018 - flown once per planner, timed apart
    t_pool = time.perf_counter() - t0
    t0 = time.perf_counter()
    edges = planner.connect(a, b)
    sec = time.perf_counter() - t0
    c = planner.check.counts
    return {"seconds": sec, "pool_s": t_pool, "edges_per_s": len(a) / sec,
            "steps": planner.rollout_steps, "steps_per_s": planner.rollout_steps / sec,
            "kept": int(edges.ok.sum()), "check_s": c.seconds,
            "check_us_per_state": 1e6 * c.seconds / max(c.states, 1),
            "fcl_share": c.fcl_states / max(c.states, 1), "ok": edges.ok}


def _spin(stop) -> None:
    x = np.ones(256)
    while not stop.is_set():
        x = np.sqrt(x * 1.0000001)


def time_policy(policy, batch: int, repeats: int) -> float:
    obs = np.random.default_rng(0).normal(size=(batch, 18)).astype(np.float32)
    policy.act(obs)
    t0 = time.perf_counter()
    for _ in range(repeats):
        policy.act(obs)
    return (time.perf_counter() - t0) / repeats


def thread_table(policy, default: int) -> list[tuple]:
    """Per-call times of ``policy.act`` at ``default`` threads and at 1, idle and contended."""
    import torch

    rows = []
    for contended in (False, True):
        stop = mp.Event()
        proc = None
        if contended:
            proc = mp.Process(target=_spin, args=(stop,), daemon=True)
            proc.start()
            time.sleep(0.5)
        try:
            for batch in (1, 20, 400, 4000):
                reps = 400 if batch <= 20 else 60 if batch <= 400 else 15
                per = {}
                for threads in (default, 1):
                    torch.set_num_threads(threads)
                    per[threads] = time_policy(policy, batch, reps)
                rows.append((contended, batch, default, per[default], per[1]))
        finally:
            stop.set()
            if proc is not None:
                proc.join(5)
    torch.set_num_threads(1)
    return rows


def main() -> int:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--edges", type=int, default=100)
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agents", default="net,shield")
    parser.add_argument("--skip-threads", action="store_true")
    args = parser.parse_args()
    default_threads = torch.get_num_threads()
    world = UrbanWorld.load("downtown")
    a, b = candidate_edges(world, args.edges, args.seed)
    length = np.linalg.norm(b - a, axis=1)
    print(f"downtown: {len(a)} candidate edges of {length.min():.1f}-{length.max():.1f} m "
          f"(mean {length.mean():.1f}), {args.rollouts} rollouts each, seed {args.seed}")
    torch.set_num_threads(1)
    results = {}
    print("| agent | torch threads | seconds | edges/s | rollout steps | steps/s | kept | "
          "scene check s | us/state | states to FCL | hand-over pool s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.agents.split(","):
        agent = load_agent(shield=name == "shield")
        r = validate(world, agent, a, b, args.rollouts, args.seed)
        results[name] = r
        print(f"| {name} | 1 | {r['seconds']:.1f} | {r['edges_per_s']:.2f} | {r['steps']:,} | "
              f"{r['steps_per_s']:,.0f} | {r['kept']} | {r['check_s']:.2f} | "
              f"{r['check_us_per_state']:.1f} | {r['fcl_share']:.2%} | {r['pool_s']:.1f} |",
              flush=True)
    if args.skip_threads:
        return 0
    policy = load_agent(shield=False)
    print(f"\npolicy forward pass (TorchPolicy.act), ms per call; torch default "
          f"{default_threads} threads vs 1:")
    print("| other core | batch | default threads ms | 1 thread ms | ratio |")
    print("|---|---:|---:|---:|---:|")
    for contended, batch, _, t_def, t_one in thread_table(policy, default_threads):
        print(f"| {'busy' if contended else 'idle'} | {batch} | {t_def * 1e3:.3f} | "
              f"{t_one * 1e3:.3f} | {t_def / t_one:.1f}x |", flush=True)
    # end to end, alternating the thread counts (the machine's load drifts): a small batch
    # (the query's attach edges: 5 edges x 4 rollouts) and the whole set
    print(f"\nedge validation with the network alone, best of 2 alternating runs, torch "
          f"{default_threads} threads vs 1:")
    print("| edges x rollouts | default threads s | 1 thread s | ratio |")
    print("|---|---:|---:|---:|")
    for m, n in ((5, 4), (len(a), args.rollouts)):
        best = {default_threads: np.inf, 1: np.inf}
        verdicts = {}
        for _ in range(2):
            for threads in (default_threads, 1):
                torch.set_num_threads(threads)
                r = validate(world, policy, a[:m], b[:m], n, args.seed)
                best[threads] = min(best[threads], r["seconds"] + r["pool_s"])
                verdicts[threads] = r["ok"]
        print(f"| {m} x {n} | {best[default_threads]:.2f} | {best[1]:.2f} | "
              f"{best[default_threads] / best[1]:.1f}x |", flush=True)
        if not np.array_equal(verdicts[default_threads], verdicts[1]):
            print("WARNING: verdicts differ between thread counts")
    torch.set_num_threads(1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
