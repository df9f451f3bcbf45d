"""``cargo-prm urban eval-prm``: PRM-SL against PRM-RL on long random queries across a city.

Queries: ``--queries`` random start/goal pairs at least ``--min-distance`` (1 km) apart in the
scene, both free for the whole vehicle with the agent's 0.5 m at-rest tolerance of room
(:mod:`urban.end_room`), in the altitude band, with a clear take-off column under the start
and a clear descent to the ground (or a roof) under the goal, so that each route is also a
flyable delivery mission. Each query is planned twice:

* PRM-SL: the straight-line roadmap of ``cargo-prm urban plan`` (``--sl-nodes`` nodes,
  connection distance ``--sl-connection-distance``), shortest path, shortcut-smoothed;
* PRM-RL: one lazily validated roadmap of the swing-free agent shared by all queries
  (:mod:`urban.prm_rl_cli`; ``--nodes``, 60 m edges, ``--rollouts`` per edge, threshold
  ``--threshold``), the most reliable path (``--objective``; ties to judged paths), not
  smoothed (a shortcut would need new rollouts and replace judged legs); every verdict a
  query needed stays cached for the next.

Then every route is flown by the executive (:mod:`urban.fly_sim`'s machinery: pass-through
switches inside 1 m, at rest at the goal, every state's swept vehicle checked against the
buildings and the band, the rollouts' wind, gusts and noise), all queries of a method in one
batch: the agent on the PRM-SL route, the agent on the PRM-RL route, and the naive PD
controller (:class:`urban.controllers.PDController`) on the PRM-SL route. A query without a
path counts as a failure of that method (``no_path``).

Seeds (``urban/seeds.py``): ``--seed S`` draws the queries (``[S, 1]``), the roadmaps' nodes
(``S``), the rollouts' noise and hand-over pool (``S``) and the flights' noise (``S + 1``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError, NoPathError

METHODS = ("agent on PRM-SL", "agent on PRM-RL", "PD on PRM-SL")


def draw_queries(world, n: int, min_distance: float, rng: np.random.Generator,
                 tries: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) starts and goals (scene ENU m) at least ``min_distance`` apart horizontally and
    in 3-D, free for the vehicle with the agent's at-rest tolerance of room
    (:mod:`urban.end_room`), with a clear take-off under the start and a clear descent under
    the goal."""
    from urban.end_room import ends_have_room
    from urban.flight_checks import check_landing, check_takeoff

    lo, hi = world.space.low, world.space.high
    if np.hypot(*(hi[:2] - lo[:2])) < min_distance:
        raise InputError(f"the scene is {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m: no two "
                         f"points lie {min_distance:g} m apart; lower --min-distance")
    checker = world.checker

    def usable(points: np.ndarray, end: str) -> np.ndarray:
        ok = checker.points_free(points) & world.space.contains(points)
        cable = checker.vehicle.cable_length * np.eye(3)[2]
        ok &= ~checker.inside(points) & ~checker.inside(points - cable)
        ok[ok] = ends_have_room(checker, points[ok])
        for i in np.flatnonzero(ok):
            try:
                if end == "start":
                    check_takeoff(checker, points[i])
                else:
                    try:
                        check_landing(checker, points[i], "ground")
                    except InputError:
                        check_landing(checker, points[i], "roof")
            except InputError:
                ok[i] = False
        return ok

    starts, goals = [], []
    for _ in range(tries):
        m = 4 * (n - len(starts)) + 8
        a = world.space.sample(m, rng)
        b = world.space.sample(m, rng)
        far = np.linalg.norm(a[:, :2] - b[:, :2], axis=1) >= min_distance
        a, b = a[far], b[far]
        if not len(a):
            continue
        good = usable(a, "start")
        good[good] &= usable(b[good], "goal")
        starts += list(a[good])
        goals += list(b[good])
        if len(starts) >= n:
            break
    if len(starts) < n:
        raise InputError(f"found only {len(starts)} of {n} queries {min_distance:g} m apart "
                         "with free ends in this scene; lower --min-distance or --queries")
    return np.asarray(starts[:n]), np.asarray(goals[:n])


def landing_z(world, goal: np.ndarray) -> float:
    """The landing surface under ``goal``: the ground, else the roof below it."""
    from urban.flight_checks import check_landing

    try:
        return check_landing(world.checker, goal, "ground")
    except InputError:
        return check_landing(world.checker, goal, "roof")


def route_flights(world, controller, paths: list[np.ndarray], conditions):
    """The simulator and executive that fly ``paths`` ((k_i, 3) waypoints each, scene ENU m)
    in one batch as eval-prm flies them: pass-through switches inside the task's radius, at
    rest at each path's last waypoint, a time limit of the sum of every leg's time-out; the
    controller's per-flight state reset. Returns ``(simulator, executive)``."""
    from cargo_prm.executive import Executive
    from urban.prm_rl import flight_simulator

    sim = flight_simulator(world, len(paths), conditions, agent=controller)
    limit = float(sum(conditions.leg_limit(np.linalg.norm(np.diff(p, axis=0), axis=1)).sum()
                      for p in paths))
    exe = Executive(switch_radius=sim.task.pass_radius, goal_radius=sim.task.goal_radius,
                    time_limit=limit, arrive_on_success=True)
    if hasattr(controller, "reset"):
        controller.reset()
    return sim, exe


def fly_routes(world, controller, routes: list[np.ndarray | None], seed: int, conditions,
               progress=None, label: str = "flying") -> dict:
    """Fly every route that exists (None: no path) in one batch; per route the outcome
    (``reached``, ``swing``, ``building``, ``band``, ``timeout``, ``no path``), flight time
    (s) and largest swing (deg)."""
    from cargo_prm.executive import REACHED, TIMEOUT
    from urban.fly_sim import TelemetryRecorder
    from urban.prm_rl import seed_keys

    n = len(routes)
    have = [i for i, r in enumerate(routes) if r is not None]
    outcome = np.array(["no path"] * n, dtype=object)
    flight_time = np.full(n, np.nan)
    swing = np.full(n, np.nan)
    if not have:
        return {"outcome": outcome, "time_s": flight_time, "max_swing_deg": swing}
    paths = [routes[i] for i in have]
    sim, exe = route_flights(world, controller, paths, conditions)
    from cargo_prm.progress import resolve

    with resolve(progress).task(label, unit="steps") as task:
        rec = TelemetryRecorder(sim, task, rows=False)
        result = exe.run(rec, controller, paths, None, keys=seed_keys(seed, n)[have],
                         finals=np.stack([p[-1] for p in paths]))
    causes = {"swing over the bound": "swing", "out of the band": "band",
              "collision with a building": "building"}
    for row, i in enumerate(have):
        code = int(result.outcome[row])
        if code == REACHED:
            outcome[i] = "reached"
        elif code == TIMEOUT:
            outcome[i] = "timeout"
        else:
            outcome[i] = causes.get(rec.cause[row], "collision")
        flight_time[i] = result.time[row]
        swing[i] = rec.max_swing[row]
    return {"outcome": outcome, "time_s": flight_time, "max_swing_deg": swing}


def summarise(flown: dict, routes: list[np.ndarray | None]) -> dict:
    """Per method figures: success (fraction), counts per failure kind, means over the
    arrived flights."""
    out = flown["outcome"]
    ok = out == "reached"
    lengths = np.array([np.nan if r is None else
                        float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum()) for r in routes])
    legs = np.array([np.nan if r is None else len(r) - 1 for r in routes], dtype=float)

    def mean(x, where):
        return float(np.mean(x[where])) if np.any(where) else None

    return {"queries": int(len(out)), "success": float(ok.mean()) if len(out) else 0.0,
            "reached": int(ok.sum()), "bound_violations": int(np.sum(out == "swing")),
            "collisions_building": int(np.sum(out == "building")),
            "collisions_band": int(np.sum(out == "band")),
            "collisions_other": int(np.sum(out == "collision")),
            "timeouts": int(np.sum(out == "timeout")), "no_path": int(np.sum(out == "no path")),
            "mean_flight_time_s": mean(flown["time_s"], ok),
            "mean_path_length_m": mean(lengths, np.isfinite(lengths)),
            "min_path_length_m": float(np.nanmin(lengths)) if np.isfinite(lengths).any()
            else None,
            "mean_legs": mean(legs, np.isfinite(legs)),
            "max_swing_deg": float(np.nanmax(flown["max_swing_deg"]))
            if np.isfinite(flown["max_swing_deg"]).any() else None}


def eval_prm(args, progress=None) -> dict:
    """The whole evaluation (module docstring); returns the JSON report."""
    from cargo_prm.lazy import LazyRoadmap, QueryStats
    from cargo_prm.query import query
    from cargo_prm.roadmap import Roadmap
    from urban.collision import AltitudeBand
    from urban.controllers import PDController
    from urban.prm_rl import (
        NO_MARGINS,
        RLPlannerConfig,
        RolloutConditions,
        UrbanRollout,
        ValidationMargins,
        load_agent,
        single_thread_torch,
    )
    from urban.prm_rl_cli import edge_estimate, rl_query
    from urban.seeds import seed_kind
    from urban.world import UrbanWorld

    single_thread_torch()
    band = AltitudeBand(*args.alt_band) if args.alt_band is not None else AltitudeBand()
    world = UrbanWorld.load(args.scene, band)
    seed = int(args.seed)
    rng = np.random.default_rng([seed, 1])
    starts, goals = draw_queries(world, args.queries, args.min_distance, rng)
    dist = np.linalg.norm(goals - starts, axis=1)
    print(f"queries   {args.queries} in {world.scene.name}, start-goal {dist.min():.0f}-"
          f"{dist.max():.0f} m (>= {args.min_distance:g}), seed {seed} ({seed_kind(seed)} "
          "set)", flush=True)
    report: dict = {"scene": world.scene.name, "queries": args.queries, "seed": seed,
                    "seed_set": seed_kind(seed), "min_distance_m": args.min_distance,
                    "band_m": [band.min_height, band.max_height]}

    # PRM-SL
    t0 = time.perf_counter()
    sl = Roadmap.build(world.space, world.planner, args.sl_nodes,
                       connection_distance=args.sl_connection_distance, seed=seed,
                       meta=world.meta(), progress=progress)
    sl_build = time.perf_counter() - t0
    sl_routes: list[np.ndarray | None] = []
    for s, g in zip(starts, goals, strict=True):
        try:
            sl_routes.append(query(sl, world.planner, s, g, smooth=True).waypoints)
        except NoPathError:
            sl_routes.append(None)
    print(f"PRM-SL    {sl.n_nodes} nodes, {sl.n_edges} edges, built in {sl_build:.1f} s; "
          f"{sum(r is not None for r in sl_routes)} of {args.queries} queries answered",
          flush=True)

    # PRM-RL: one lazy roadmap for every query
    agent = load_agent(args.policy, shield=not args.no_shield)
    conditions = RolloutConditions()
    margins = NO_MARGINS if args.no_margins else ValidationMargins()
    rl = UrbanRollout(world, agent, RLPlannerConfig(n_rollouts=args.rollouts,
                                                    threshold=args.threshold, seed=seed,
                                                    max_distance=args.connection_distance,
                                                    margins=margins),
                      conditions)
    t0 = time.perf_counter()
    lazy = LazyRoadmap.build(world.space, rl, args.nodes, estimate=edge_estimate(),
                             connection_distance=args.connection_distance, seed=seed,
                             meta=world.meta())
    rl_build = time.perf_counter() - t0
    print(f"PRM-RL    {args.nodes} nodes, {lazy.n_candidates:,} candidate edges (geometric, "
          f"{rl_build:.1f} s); agent {agent.name}, {args.rollouts} rollouts per edge",
          flush=True)
    rl_routes: list[np.ndarray | None] = []
    per_query = []
    t_rl = time.perf_counter()
    for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
        stats = QueryStats()
        try:
            path = rl_query(lazy, rl.for_query(s, g), s, g, objective=args.objective,
                            stats=stats, quiet=True)
            rl_routes.append(path.waypoints)
            expected = float(path.success_probability)
        except NoPathError:
            rl_routes.append(None)
            expected = None
        per_query.append({"seconds": stats.seconds, "rounds": stats.rounds,
                          "rolled_out": stats.validated_roadmap_edges
                          + stats.validated_attach_edges, "refused": stats.rejected,
                          "bridge_nodes": stats.bridge_nodes,
                          "success_probability": expected})
        print(f"query {i + 1:>3}/{args.queries} {dist[i]:.0f} m: "
              + ("no path" if rl_routes[-1] is None else
                 f"{len(rl_routes[-1]) - 1} legs, P {expected:.3f}")
              + f", {stats.rounds} searches, {per_query[-1]['rolled_out']} edges rolled out "
              f"({stats.rejected} refused) in {stats.seconds:.1f} s; "
              f"{lazy.n_validated:,} judged in all", flush=True)
        if args.roadmap is not None:
            lazy.save(args.roadmap)
    rl_seconds = time.perf_counter() - t_rl
    if args.missions_dir is not None:
        write_missions(world, args.missions_dir, rl_routes)

    # flights
    flights = {}
    for method, controller, routes in (
            ("agent on PRM-SL", agent, sl_routes), ("agent on PRM-RL", agent, rl_routes),
            ("PD on PRM-SL", PDController(a_max=conditions.task().action_scale), sl_routes)):
        t0 = time.perf_counter()
        flown = fly_routes(world, controller, routes, seed + 1, conditions, progress,
                           label=f"flying: {method}")
        flights[method] = summarise(flown, routes)
        flights[method]["fly_s"] = time.perf_counter() - t0
        flights[method]["per_query"] = [str(o) for o in flown["outcome"]]
        print(f"flown     {method}: {flights[method]['reached']} of {args.queries} reached "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    kept = int(np.count_nonzero(lazy.validated & lazy.ok))
    report["methods"] = flights
    report["roadmaps"] = {
        "prm-sl": {"nodes": sl.n_nodes, "edges": sl.n_edges,
                   "connection_distance_m": args.sl_connection_distance, "build_s": sl_build},
        "prm-rl": {"nodes": args.nodes, "candidates": lazy.n_candidates,
                   "judged": lazy.n_validated, "kept": kept,
                   "connection_distance_m": args.connection_distance,
                   "geometric_build_s": rl_build, "queries_s": rl_seconds,
                   "first_query_s": per_query[0]["seconds"] if per_query else None,
                   "rollouts": args.rollouts, "threshold": args.threshold,
                   "margins": {"clearance_m": margins.clearance,
                               "time_fraction": margins.time_fraction},
                   "agent": agent.name, "validation": "lazy"}}
    report["prm_rl_queries"] = per_query
    return report


def write_missions(world, folder: Path, routes: list[np.ndarray | None]) -> None:
    """Every PRM-RL route as ``query_NNN.plan`` (take-off under the start, land at the goal)."""
    from cargo_prm.missions import write_mission
    from urban.delivery import delivery_mission

    written = 0
    for i, route in enumerate(routes):
        if route is None:
            continue
        mission = delivery_mission(world, route, land_z=landing_z(world, route[-1]),
                                   name=f"{world.scene.name} eval-prm query {i + 1}")
        write_mission(folder / f"query_{i + 1:03d}.plan", mission)
        written += 1
    print(f"wrote     {written} PRM-RL missions to {folder}", flush=True)
