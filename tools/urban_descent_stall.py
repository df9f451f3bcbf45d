#!/usr/bin/env python3
"""The swing-free agent's legs by climb angle: where its flight times have a tail (issue 11).

    python tools/urban_descent_stall.py [--length 40] [--per-angle 48] [--moving]
        [--seed 10298]

Flies legs of ``--length`` metres from rest (``--moving``: from the PRM-RL hand-over pool, as
roadmap edges start) in free air, with the rollouts' wind, gusts and noise
(:class:`urban.prm_rl.RolloutConditions`), at climb angles from -90 (straight down) to +90
degrees in 15-degree steps, 12 headings each, the network alone inside its shipped wrapper;
per angle it prints the arrivals, the time-outs (the leg's own time-out, 20 s + 1 s per
1.5 m), the mean and longest flight time, the flights slower than the validation's time
fraction (0.75 of the time-out, time-outs included) and how far the flights rose above the
straight leg. Free air: no buildings and no altitude band, so the band guard that caps the
climb under the city's ceiling never acts. What it showed (README, "The report run on the final
product"): legs descending at 30-45 degrees have a tail of stalls, a hover at 0.1-0.5 m/s for
up to 20 s before the agent flies on, that no other angle has.

Seeds: a selection seed (``urban/seeds.py``); nothing reported from it was chosen on it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.torch_policy import single_thread_torch  # noqa: E402

ANGLES_DEG = np.arange(-90, 91, 15)
HEADINGS_DEG = np.arange(0, 360, 30)


def fly_legs(agent, length: float, per_angle: int, pool: np.ndarray | None, seed: int,
             conditions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(n,) climb angles (degrees), outcomes (``reached``, ``violation``, ``timeout``),
    arrival times (s, NaN where none) and the highest point each flight reached above the
    straight leg's height there (m) of ``per_angle`` legs per angle, all in one batch."""
    from urban.prm_rl import SlungLoadBatch, seed_keys

    repeats = max(1, int(np.ceil(per_angle / len(HEADINGS_DEG))))
    el, az, _ = np.meshgrid(np.radians(ANGLES_DEG), np.radians(HEADINGS_DEG),
                            np.arange(repeats), indexing="ij")
    el, az = el.ravel(), az.ravel()
    n = len(el)
    offset = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)
    starts = np.tile([0.0, 0.0, 200.0], (n, 1))  # free air, far from any band
    goals = starts + length * offset
    sim = SlungLoadBatch(n, None, conditions=conditions, pool=pool, agent=agent)
    obs = sim.reset(starts, goals, None, keys=seed_keys(seed, n))
    agent.reset()
    outcome = np.full(n, "timeout", dtype=object)
    arrival = np.full(n, np.nan)
    above = np.full(n, -np.inf)
    alive = np.arange(n)
    direction = offset / np.linalg.norm(offset, axis=1, keepdims=True)
    while len(alive):
        obs, done, ok, bad = sim.step(agent.act(obs))
        rel = sim.positions() - starts[alive]
        along = np.clip(np.sum(rel * direction[alive], axis=1), 0.0, length)
        line_z = along * direction[alive, 2]
        above[alive] = np.maximum(above[alive], rel[:, 2] - line_z)
        arrival[alive[ok]] = sim.elapsed()[ok]
        outcome[alive[ok]] = "reached"
        outcome[alive[bad]] = "violation"
        keep = ~done
        sim.select(np.flatnonzero(keep))
        obs, alive = obs[keep], alive[keep]
    return np.degrees(el), outcome, arrival, above


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length", type=float, default=40.0, help="leg length, m (<= 60)")
    ap.add_argument("--per-angle", type=int, default=96)
    ap.add_argument("--moving", action="store_true", help="start from the hand-over pool")
    ap.add_argument("--seed", type=int, default=10_298)
    args = ap.parse_args(argv)
    if not 0 < args.length <= 60 or args.per_angle < 1:
        print("error: --length must lie in (0, 60] m and --per-angle be 1 or more")
        return 2

    from urban.dynamics import QuadLoadParams
    from urban.prm_rl import RolloutConditions, handover_states, load_agent
    from urban.seeds import seed_kind

    if seed_kind(args.seed) != "selection":
        print("error: use a selection seed (urban/seeds.py)")
        return 2
    single_thread_torch()
    agent = load_agent(None, shield=False)
    conditions = RolloutConditions()
    pool = None
    if args.moving:
        pool = handover_states(agent, conditions, QuadLoadParams(), args.seed,
                               (4.0, max(15.0, args.length)))
    angle, outcome, arrival, above = fly_legs(agent, args.length, args.per_angle, pool, args.seed,
                                       conditions)
    limit = float(conditions.leg_limit(args.length))
    print(f"{args.length:g} m legs from {'the hand-over pool' if args.moving else 'rest'}, "
          f"time-out {limit:.1f} s, seed {args.seed}")
    print("angle  reached  violations  time-outs  mean s  longest s  over 0.75 of time-out"
          "  climb over the leg, median (max) m")
    for a in ANGLES_DEG:
        m = np.isclose(angle, a)
        t = arrival[m]
        print(f"{a:+5d}  {np.sum(outcome[m] == 'reached'):>4}/{m.sum():<4} "
              f"{np.sum(outcome[m] == 'violation'):>6}  {np.sum(outcome[m] == 'timeout'):>9}  "
              f"{np.nanmean(t) if np.isfinite(t).any() else np.nan:6.1f}  "
              f"{np.nanmax(t) if np.isfinite(t).any() else np.nan:9.1f}  "
              f"{np.sum(t > 0.75 * limit) + np.sum(outcome[m] == 'timeout'):>6}  "
              f"{np.median(above[m]):6.1f} ({above[m].max():.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
