#!/usr/bin/env python3
"""Hard query ends of urban PRM-RL: near a wall, or with few roadmap nodes in reach (issue 11).

    python tools/urban_end_study.py [--seeds 10100 10139] [--max-clearance 1.0]
        [--end-radius 0 1] [--flights 4] [--out study.json]

From the queries ``cargo-prm urban eval-prm`` draws on each selection seed of the range
(100 per seed, >= 1 km), it keeps those with an end closer than ``--max-clearance`` metres
beyond the vehicle's volume to a building, or with fewer than 3 nodes within 60 m of the
roadmap of the range's first seed (5,000 nodes, the eval-prm default). Every kept query is
planned on that one lazily validated roadmap (the most reliable path, eval-prm's query with
its bridge nodes), once per ``--end-radius`` (:class:`urban.prm_rl.ValidationMargins`: 0, the
margin everywhere; r, waived within r m of the query's ends), and every route found is
flown ``--flights`` times by the executive with the rollouts' noise and wind (the seed's
successor's noise keys). Prints, per setting: answered, flights reached, failures by kind.

Seeds: selection seeds only (``urban/seeds.py``): this chooses a setting.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.torch_policy import single_thread_torch  # noqa: E402


def hard_queries(world, seeds, max_clearance: float, roadmap) -> list[dict]:
    """The queries of ``seeds`` with an end near a wall or short of roadmap nodes."""
    from cargo_prm.query import _neighbours
    from urban.eval_prm import draw_queries

    v = world.checker.vehicle
    out = []
    for seed in seeds:
        starts, goals = draw_queries(world, 100, 1000.0, np.random.default_rng([seed, 1]))
        for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
            ends = np.stack([s, g])
            quad = world.checker.clearance(ends) - v.r_quad
            load = world.checker.clearance(ends - [0, 0, v.cable_length]) - v.r_load
            gap = np.minimum(quad, load)
            nodes = [len(_neighbours(roadmap, e)) for e in ends]
            why = []
            if gap.min() < max_clearance:
                why.append(f"{'start' if gap[0] < gap[1] else 'goal'} {gap.min():.2f} m "
                           "from a wall")
            if min(nodes) < 3:
                why.append(f"{min(nodes)} nodes in reach")
            if why:
                out.append({"seed": int(seed), "query": i + 1, "start": s, "goal": g,
                            "why": "; ".join(why)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=(10_100, 10_139),
                    help="first and last selection seed")
    ap.add_argument("--max-clearance", type=float, default=1.0)
    ap.add_argument("--end-radius", type=float, nargs="+", default=(0.0, 1.0))
    ap.add_argument("--flights", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    from cargo_prm.errors import NoPathError
    from cargo_prm.lazy import LazyRoadmap, QueryStats
    from urban.collision import AltitudeBand
    from urban.eval_prm import fly_routes
    from urban.prm_rl import (
        RLPlannerConfig,
        RolloutConditions,
        UrbanRollout,
        ValidationMargins,
        load_agent,
    )
    from urban.prm_rl_cli import edge_estimate, rl_query
    from urban.seeds import seed_kind
    from urban.world import UrbanWorld

    single_thread_torch()
    first, last = args.seeds
    seeds = range(first, last + 1)
    if any(seed_kind(s) != "selection" for s in (first, last)):
        print("error: the study chooses a setting: use selection seeds (urban/seeds.py)")
        return 2
    world = UrbanWorld.load(None, AltitudeBand())
    agent = load_agent(None, shield=False)
    conditions = RolloutConditions()
    report: dict = {"seeds": [first, last], "settings": {}}
    queries = None
    for radius in args.end_radius:
        margins = ValidationMargins(end_radius=radius)
        rl = UrbanRollout(world, agent, RLPlannerConfig(seed=first, margins=margins),
                          conditions)
        lazy = LazyRoadmap.build(world.space, rl, 5000, estimate=edge_estimate(),
                                 connection_distance=60.0, seed=first, meta=world.meta())
        if queries is None:
            queries = hard_queries(world, seeds, args.max_clearance, lazy.base)
            print(f"{len(queries)} hard queries on seeds {first}-{last}", flush=True)
            report["queries"] = [{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                  for k, v in q.items()} for q in queries]
        routes, t0 = [], time.perf_counter()
        for q in queries:
            stats = QueryStats()
            try:
                routes.append(rl_query(lazy, rl.for_query(q["start"], q["goal"]), q["start"],
                                       q["goal"], objective="reliability", stats=stats,
                                       quiet=True).waypoints)
            except NoPathError:
                routes.append(None)
            print(f"  end radius {radius:g}: seed {q['seed']} query {q['query']} ({q['why']}):"
                  f" {'no path' if routes[-1] is None else f'{len(routes[-1]) - 1} legs'}, "
                  f"{stats.bridge_nodes} bridges, {stats.seconds:.1f} s", flush=True)
        plan_s = time.perf_counter() - t0
        flown = fly_routes(world, agent, routes * args.flights, last + 1, conditions)
        out = np.asarray(flown["outcome"], dtype=object).reshape(args.flights, len(queries))
        kinds, counts = np.unique(out, return_counts=True)
        answered = sum(r is not None for r in routes)
        reached = int(np.sum(out == "reached"))
        print(f"end radius {radius:g} m: {answered} of {len(queries)} answered "
              f"({plan_s:.0f} s); {reached} of {out.size} flights reached; "
              + ", ".join(f"{k} {c}" for k, c in zip(kinds, counts, strict=True)), flush=True)
        report["settings"][str(radius)] = {
            "answered": answered, "flights": int(out.size), "reached": reached,
            "outcomes": {str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
            "per_query": [[str(o) for o in row] for row in out.T], "plan_s": plan_s}
    if args.out is not None:
        from cargo_prm.atomic import atomic_write

        with atomic_write(args.out, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
