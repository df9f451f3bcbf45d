#!/usr/bin/env python3
"""Re-fly the PRM-RL routes of a ``cargo-prm urban eval-prm`` run exactly as it flew them.

    python tools/replay_eval_routes.py MISSIONS_DIR ROADMAP.npz --seed S --queries N
        [--show 24,79] [--csv DIR] [--no-shield]

``MISSIONS_DIR`` and ``ROADMAP.npz``: the run's ``--missions-dir`` and ``--roadmap``; ``--seed``
and ``--queries``: its own. Each mission's cruise route (:func:`urban.fly_sim.mission_route`)
has its inner waypoints snapped back to the roadmap's nodes and its ends to the run's queries
(the WGS84 round trip moves them by nanometres), and all routes are flown in ONE batch with
the run's flight keys (``seed_keys(seed + 1, N)``): the executive's flights agree with a
flight flown alone only to the batched matmul's rounding (1e-6 m), which decides a marginal
flight, so only the whole batch reproduces the run. Prints every route that did not arrive
(and those in ``--show``) with its cause, time and leg; ``--csv DIR`` writes the telemetry of
the shown routes (``query_NNN.csv``, the columns of ``cargo-prm urban fly-sim --csv``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.torch_policy import single_thread_torch  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("missions", type=Path)
    p.add_argument("roadmap", type=Path)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--queries", type=int, required=True)
    p.add_argument("--min-distance", type=float, default=1000.0)
    p.add_argument("--show", default="", help="queries to print in any case (1-based)")
    p.add_argument("--csv", type=Path)
    p.add_argument("--no-shield", action="store_true")
    args = p.parse_args(argv)
    from cargo_prm.executive import OUTCOMES, REACHED
    from cargo_prm.lazy import LazyRoadmap
    from cargo_prm.missions import read_mission
    from urban.collision import AltitudeBand
    from urban.eval_prm import draw_queries, route_flights
    from urban.fly_sim import TelemetryRecorder, mission_route, write_telemetry
    from urban.prm_rl import RolloutConditions, load_agent, seed_keys
    from urban.world import UrbanWorld

    single_thread_torch()
    world = UrbanWorld.load(None, AltitudeBand())
    starts, goals = draw_queries(world, args.queries, args.min_distance,
                                 np.random.default_rng([args.seed, 1]))
    nodes = LazyRoadmap.load(args.roadmap).base.nodes
    ids, routes = [], []
    for q in range(1, args.queries + 1):
        f = args.missions / f"query_{q:03d}.plan"
        if not f.exists():
            continue  # no path: not flown
        r = mission_route(world, read_mission(f))
        r[0], r[-1] = starts[q - 1], goals[q - 1]
        for i in range(1, len(r) - 1):
            d = np.abs(nodes - r[i]).max(axis=1)
            j = int(np.argmin(d))
            if d[j] > 1e-5:
                print(f"query {q}: waypoint {i} is no roadmap node", file=sys.stderr)
                return 2
            r[i] = nodes[j]
        ids.append(q)
        routes.append(r)
    agent = load_agent(None, shield=not args.no_shield)
    sim, exe = route_flights(world, agent, routes, RolloutConditions())
    rec = TelemetryRecorder(sim, None, rows=args.csv is not None)
    keys = seed_keys(args.seed + 1, args.queries)[np.array(ids) - 1]
    res = exe.run(rec, agent, routes, None, keys=keys, finals=np.stack([r[-1] for r in routes]))
    show = {int(x) for x in args.show.split(",") if x}
    table = rec.table() if args.csv is not None else None
    for k, q in enumerate(ids):
        if res.outcome[k] == REACHED and q not in show:
            continue
        print(f"query {q}: {OUTCOMES[int(res.outcome[k])]} {rec.cause[k]!r} after "
              f"{res.time[k]:.1f} s, {res.legs_done[k]} of {len(routes[k]) - 1} legs done, "
              f"largest swing {rec.max_swing[k]:.2f} deg")
        if table is not None:
            args.csv.mkdir(parents=True, exist_ok=True)
            write_telemetry(args.csv / f"query_{q:03d}.csv", table[table[:, 0] == k])
    print(f"{int(np.sum(res.outcome == REACHED))} of {len(ids)} routes arrived")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
