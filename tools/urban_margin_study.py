#!/usr/bin/env python3
"""Which validation margins catch the failure tails of urban PRM-RL edges (issue 11).

    python tools/urban_margin_study.py ROADMAP.npz [--seed 10260] [--queries 40]
        [--out study.npz]

``ROADMAP.npz``: the ``--roadmap`` file of a selection-seed ``cargo-prm urban eval-prm`` run
(``--no-shield --no-margins``, same ``--seed``), whose cached verdicts give accepted edges.
Four groups of edges, each rolled out many times by :class:`urban.prm_rl.UrbanRollout`'s own
simulator with the margins off (the rollouts' first 20 keys are the validation's, so they
reproduce its verdict; the rest estimate the edge's true failure rate):

* first legs: 2 random attach edges (nodes within 60 m) from each query's start, from rest
  (150 rollouts each);
* route edges: 150 accepted roadmap edges, from the hand-over pool (50 each);
* near buildings: candidate edges whose straight segment passes 0.3-3 m outside the
  vehicle's volume from a building, 60 from rest and 60 from the pool (100 each).

Per candidate margin it prints how many edges the 20 validation rollouts would still accept
(at most 2 misses of 20, the 0.9 threshold) and those edges' expected failures (the sum of
their measured failure rates). A rollout's clearance is taken from the quadrotor's and the
load's centres at each control step (Open3D's distance less their radii). Seeds: selection
seeds (``urban/seeds.py``), as this chooses a setting.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.torch_policy import single_thread_torch  # noqa: E402

N_VALIDATION = 20
FAR = np.array([1e6, 1e6, 1e6])  # an origin / delivery no edge touches


def roll(world, planner, edges, total: int) -> dict:
    """Rollouts 0..total-1 of every edge ``(a, b, origin, delivery)``: per rollout the
    outcome, time (s), smallest clearance (m); per edge its time-out (s)."""
    from cargo_prm.keyed_noise import edge_keys

    a = np.array([e[0] for e in edges])
    b = np.array([e[1] for e in edges])
    planner.origins = np.array([e[2] for e in edges])
    planner.deliveries = np.array([e[3] for e in edges])
    keys = edge_keys(planner.seed, a, b, total)
    n = len(keys)
    of = np.repeat(np.arange(len(a)), total)
    sim = planner.make_simulator(n)
    obs = sim.reset(a[of], b[of], None, keys=keys)
    checker, vehicle = world.checker, world.checker.vehicle
    alive = np.arange(n)
    outcome = np.full(n, "", dtype=object)
    t_end, clearance = np.zeros(n), np.full(n, np.inf)
    while alive.size:
        obs, done, ok, bad = sim.step(planner.policy.act(obs))
        c = np.minimum(checker.surface_distance(sim.positions()) - vehicle.r_quad,
                       checker.surface_distance(sim.load_positions()) - vehicle.r_load)
        clearance[alive] = np.minimum(clearance[alive], c)
        end = done | ok | bad
        j = np.flatnonzero(end)
        inner = sim.sim
        outcome[alive[j]] = np.where(ok[j], "ok", np.where(sim.collided[j], "building", np.where(
            sim.out_of_band[j] | inner.band_violation[j], "band",
            np.where(inner.swing_violation[j], "swing", "timeout"))))
        t_end[alive[j]] = sim.elapsed()[j]
        if end.any():
            keep = np.flatnonzero(~end)
            sim.select(keep)
            alive, obs = alive[keep], obs[keep]
    shape = (len(a), total)
    return {"outcome": outcome.reshape(shape).astype(str), "time": t_end.reshape(shape),
            "clearance": clearance.reshape(shape),
            "limit": planner.conditions.leg_limit(np.linalg.norm(b - a, axis=1))}


def table(name: str, d: dict, clearances, fractions) -> None:
    out, t, lim, clr = d["outcome"], d["time"], d["limit"], d["clearance"]
    true_fail = (out[:, N_VALIDATION:] != "ok").mean(axis=1)
    kinds = dict(zip(*np.unique(out[:, N_VALIDATION:][out[:, N_VALIDATION:] != "ok"],
                                return_counts=True), strict=True))
    print(f"{name}: {len(out)} edges, {out.shape[1]} rollouts each; failures past the "
          f"validation's: {kinds}")
    for cm in clearances:
        for tf in fractions:
            ok = ((out[:, :N_VALIDATION] == "ok") & (clr[:, :N_VALIDATION] >= cm)
                  & (t[:, :N_VALIDATION] <= tf * lim[:, None]))
            kept = N_VALIDATION - ok.sum(axis=1) <= 2
            print(f"  clearance {cm:.2f} m, time within {tf:.2f}: {kept.sum():3d} kept, expected "
                  f"failures {true_fail[kept].sum():.2f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("roadmap", type=Path)
    p.add_argument("--seed", type=int, default=10260)
    p.add_argument("--queries", type=int, default=40)
    p.add_argument("--out", type=Path)
    p.add_argument("--smoke", action="store_true",
                   help="a few edges and 22 rollouts per group (checks the script runs)")
    args = p.parse_args(argv)
    from cargo_prm.lazy import LazyRoadmap
    from urban.collision import AltitudeBand
    from urban.eval_prm import draw_queries
    from urban.prm_rl import (
        NO_MARGINS,
        RLPlannerConfig,
        RolloutConditions,
        UrbanRollout,
        load_agent,
    )
    from urban.seeds import seed_kind
    from urban.world import UrbanWorld

    if seed_kind(args.seed) != "selection":
        print(f"seed {args.seed} is not a selection seed (urban/seeds.py)", file=sys.stderr)
        return 2
    single_thread_torch()
    world = UrbanWorld.load(None, AltitudeBand())
    planner = UrbanRollout(world, load_agent(None, shield=False),
                           RLPlannerConfig(seed=args.seed, margins=NO_MARGINS),
                           RolloutConditions())
    lazy = LazyRoadmap.load(args.roadmap)
    nodes, cand = lazy.base.nodes, lazy.base.edges
    starts, goals = draw_queries(world, args.queries, 1000.0,
                                 np.random.default_rng([args.seed, 1]))
    rng = np.random.default_rng(0)
    first = []
    for s, g in zip(starts, goals, strict=True):
        near = np.flatnonzero(np.linalg.norm(nodes - s, axis=1) <= 60.0)
        first += [(s, nodes[j], s, g) for j in rng.choice(near, min(2, near.size), False)]
    accepted = np.flatnonzero(lazy.validated & lazy.ok)
    route = [(nodes[cand[k, 0]], nodes[cand[k, 1]], FAR, FAR + 1)
             for k in rng.choice(accepted, min(150, accepted.size), False)]
    rng = np.random.default_rng(1)
    some = rng.choice(len(cand), min(6000, len(cand)), False)
    a, b = nodes[cand[some, 0]], nodes[cand[some, 1]]
    u = np.linspace(0.0, 1.0, 25)[None, :, None]
    pts = (a[:, None] * (1 - u) + b[:, None] * u).reshape(-1, 3)
    gap = (world.checker.surface_distance(pts)
           - world.checker.vehicle.r_quad).reshape(len(some), -1).min(axis=1)
    close = some[(gap > 0.3) & (gap < 3.0)]
    print(f"{close.size} of {some.size} sampled candidates pass 0.3-3 m from a building")
    pick = rng.choice(close, min(120, close.size), False)
    rest = [(nodes[cand[k, 0]], nodes[cand[k, 1]], nodes[cand[k, 0]], FAR) for k in pick[:60]]
    moving = [(nodes[cand[k, 0]], nodes[cand[k, 1]], FAR, FAR + 1) for k in pick[60:]]
    groups = {}
    t0 = time.perf_counter()
    for name, edges, total in (("first legs", first, 150), ("route edges", route, 50),
                               ("near buildings, from rest", rest, 100),
                               ("near buildings, moving", moving, 100)):
        if args.smoke:
            edges, total = edges[:3], N_VALIDATION + 2
        groups[name] = roll(world, planner, edges, total)
        print(f"rolled {name} ({time.perf_counter() - t0:.0f} s)", flush=True)
    for name, d in groups.items():
        table(name, d, (0.0, 0.25, 0.5, 0.75), (1.0, 0.8, 0.75, 0.7))
    if args.out is not None:
        np.savez(args.out, **{f"{g}|{k}": v for g, d in groups.items() for k, v in d.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
