#!/usr/bin/env python3
"""The speed the swing-free agent never beats, for the lazy PRM-RL edge estimate.

    python tools/urban_edge_speed.py [--hops 1000] [--seed 10110] [--agents net,shield]

Lazy validation (``cargo_prm.lazy``) ranks unvalidated edges by an estimate that must not
exceed the flight time a rollout would measure: ``max(length - 2 m, 0) / speed`` (the 2 m: a
moving start lies up to 1 m from its node inside the previous waypoint's radius, and a
pass-through arrival counts 1 m from the goal). This script flies ``--hops`` pass-through
hops of 4-60 m with :class:`urban.prm_rl.SlungLoadBatch` in the rollout conditions (wind,
gusts, noise; half from rest, half from the hand-over pool of 4-60 m hops), no scene, and
prints the largest ground speed of the quadrotor at any 5 ms physics step, the largest edge
speed ``(length - 2 m) / flight time`` of a hop, and the smallest
ratio of a hop's flight time to the estimate at the speed
:data:`urban.prm_rl.ESTIMATE_SPEED` (must be at least 1). Seeds: selection seeds
(``urban/seeds.py``), as this chooses a setting.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.torch_policy import single_thread_torch  # noqa: E402
from urban.dynamics import QuadLoadParams  # noqa: E402
from urban.prm_rl import (  # noqa: E402
    ESTIMATE_RADIUS,
    ESTIMATE_SPEED,
    MAX_EDGE,
    RolloutConditions,
    SlungLoadBatch,
    handover_states,
    load_agent,
    seed_keys,
)
from urban.seeds import seed_kind  # noqa: E402


def fly(agent, n: int, seed: int) -> dict:
    cond = RolloutConditions()
    params = QuadLoadParams()
    pool = handover_states(agent, cond, params, seed, (4.0, MAX_EDGE))
    rng = np.random.default_rng(seed)
    length = rng.uniform(4.0, MAX_EDGE, n)
    direction = rng.normal(size=(n, 3)) * [1.0, 1.0, 0.2]
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    starts = np.zeros((n, 3))
    goals = starts + length[:, None] * direction
    # the first half starts at rest (rows of ``origins``: put apart), the others in motion
    starts[: n // 2, 0] += 1000.0 * np.arange(1, n // 2 + 1)
    goals[: n // 2, 0] += 1000.0 * np.arange(1, n // 2 + 1)
    sim = SlungLoadBatch(n, None, params, cond, pool, origins=starts[: n // 2])
    if hasattr(agent, "reset"):
        agent.reset()
    obs = sim.reset(starts, goals, None, keys=seed_keys(seed + 1, n))
    ids = np.arange(n)
    top = np.zeros(n)
    t_end = np.full(n, np.nan)
    ok_all = np.zeros(n, dtype=bool)
    while len(ids):
        obs, done, ok, bad = sim.step(agent.act(obs))
        speed = np.linalg.norm(sim.sim.substeps[:, :, 3:6], axis=2).max(axis=0)
        top[ids] = np.maximum(top[ids], speed)
        t_end[ids[ok]] = sim.elapsed()[ok]
        ok_all[ids[ok]] = True
        keep = ~done
        sim.select(np.flatnonzero(keep))
        ids, obs = ids[keep], obs[keep]
    estimate = np.maximum(length - ESTIMATE_RADIUS, 0.0) / ESTIMATE_SPEED
    ratio = t_end[ok_all] / np.maximum(estimate[ok_all], 1e-9)
    return {"hops": n, "arrived": int(ok_all.sum()), "top_speed": float(top.max()),
            "p99_speed": float(np.quantile(top, 0.99)),
            "min_time_over_estimate": float(ratio.min()) if ratio.size else None,
            "mean_speed": float(np.mean(length[ok_all] / t_end[ok_all])),
            "edge_speed": float(np.max(np.maximum(length[ok_all] - ESTIMATE_RADIUS, 0.0)
                                       / t_end[ok_all]))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hops", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=10_110)
    ap.add_argument("--agents", default="net,shield")
    args = ap.parse_args()
    single_thread_torch()
    print(f"seed {args.seed} ({seed_kind(args.seed)} set), {args.hops} hops of 4-{MAX_EDGE:g} m,"
          f" estimate speed {ESTIMATE_SPEED:g} m/s, radius {ESTIMATE_RADIUS:g} m")
    for name in args.agents.split(","):
        agent = load_agent(shield=name == "shield")
        t0 = time.perf_counter()
        r = fly(agent, args.hops, args.seed)
        print(f"{name:<7} arrived {r['arrived']}/{r['hops']}, top speed {r['top_speed']:.2f} "
              f"m/s (99th percentile of flights' tops {r['p99_speed']:.2f}), mean speed "
              f"{r['mean_speed']:.2f} m/s, largest (length - {ESTIMATE_RADIUS:g} m) / time "
              f"{r['edge_speed']:.2f} m/s, least time / estimate "
              f"{r['min_time_over_estimate']:.2f} ({time.perf_counter() - t0:.0f} s)",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
