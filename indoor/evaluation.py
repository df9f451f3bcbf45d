"""Evaluations of the diff-drive agent and of PRM-RL against PRM-SL and the agent alone.

* :func:`eval_agents`: short-range tasks (1-10 m) on the held-out shipped maps (env1-3 and the
  office; the agent trained on generated maps only), per agent.
* :func:`eval_prm`: long queries (start and goal at least 20 m apart), each flown with noise by
  the same agent and the same executive: straight at the goal ("rl-only"), along a PRM-SL path,
  along a PRM-RL path; plus the DDPG+PRM paper's Table II query (3, 3) -> (23, 23) on env2.

Seeds: eval-agent's README figures come from seed 0 (:data:`indoor.agent_eval.REPORT_SEED`);
the training script selected its checkpoints on other maps and seeds (:mod:`indoor.agent_eval`).
eval-prm's settings (the office roadmap's size and node sampler, the handover's covered turn,
which agent flies PRM-RL) were chosen while looking at seeds
:data:`indoor.seeds.PRM_SELECTION_SEEDS` (the office's bridge sampler on seed 0); its
README figures come from :data:`indoor.seeds.PRM_REPORT_SEED`, never looked at before the
report run.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cargo_prm.errors import NoPathError
from cargo_prm.executive import Executive
from cargo_prm.resources import scenes_dir
from cargo_prm.sampling import NodeSampler
from indoor.agent_eval import fly
from indoor.nav_sim import DiffDriveSim, NavTask
from indoor.prm_rl import (
    POLICY_DIR,
    RLPlannerConfig,
    load_policy,
    make_rl_planner,
    make_sim_factory,
    robot_for,
)
from indoor.seeds import PRM_REPORT_SEED, PRM_SELECTION_SEEDS  # noqa: F401 (re-exported)
from indoor.training_maps import TaskSampler
from indoor.world import IndoorWorld

HELD_OUT_MAPS = ("indoor/env1.txt", "indoor/env2.txt", "indoor/env3.txt", "indoor/office.yaml")
FLIGHT_TASK = NavTask()  # leg time-out 2 d / v_max + 20 s, as in training
EXECUTIVE = Executive(switch_radius=0.5, goal_radius=0.3, time_limit=1800.0)
# roadmap settings per map size: (nodes, connection distance m); the small maps use the
# DDPG+PRM paper's 350 nodes and 3 m
SMALL_ROADMAP = (350, 3.0)
OFFICE_ROADMAP = (6000, 3.0)  # chosen on PRM-SL connectivity of selection seeds 1-2
# node samplers: the small maps keep the DDPG+PRM paper's uniform nodes; on the office 30 % of
# the nodes come from bridge tests in its 1 m doors (a midpoint in the gap and a node 1 m to
# either side along the door's normal), tried on selection seed 0 only (PRM-RL 99 of 100
# there); with uniform nodes only, PRM-RL found no path through doors whose few straight
# crossing edges the agent refuses (26 of 100 queries had none in the first report run)
SMALL_SAMPLER = NodeSampler()
OFFICE_SAMPLER = NodeSampler("bridge", bridge_share=0.3, sigma=0.6, flank=1.0)
TABLE2_START, TABLE2_GOAL = (3.0, 3.0), (23.0, 23.0)



def shipped_policies() -> list[Path]:
    """The shipped agents to compare: every training candidate (``diffdrive_<algo>``; the best
    of them also ships as ``diffdrive_nav``), or ``diffdrive_nav`` alone. The edge agents
    (``diffdrive_edge*``, trained for PRM-RL's short hops) are judged by eval-prm instead."""
    stems = sorted(p.with_suffix("") for p in POLICY_DIR.glob("diffdrive_*.pt")
                   if p.stem != "diffdrive_nav" and not p.stem.startswith("diffdrive_edge"))
    return stems or [p.with_suffix("") for p in POLICY_DIR.glob("diffdrive_nav.pt")]


REPO_ROOT = Path(__file__).resolve().parents[1]


def shown_path(path: str | Path) -> str:
    """``path`` relative to the repository when it lies inside it (so that figures written to
    JSON do not record where the checkout was), else as given."""
    p = Path(path)
    try:
        return p.resolve().relative_to(REPO_ROOT).as_posix()
    except (ValueError, OSError):
        return str(path)


def _held_out_worlds() -> list[IndoorWorld]:
    return [IndoorWorld.load(scenes_dir() / m) for m in HELD_OUT_MAPS]


def eval_agents(stems: list[Path], n_tasks: int, seed: int, progress=None) -> dict:
    """Short-range tasks spread evenly over the held-out maps, per agent (``progress``: a
    :class:`cargo_prm.progress.Progress`, one stage per agent counting ended tasks)."""
    from cargo_prm.progress import resolve

    worlds = _held_out_worlds()
    share = [n_tasks // len(worlds) + (i < n_tasks % len(worlds)) for i in range(len(worlds))]
    out: dict = {"tasks": n_tasks, "seed": seed, "maps": list(HELD_OUT_MAPS), "agents": {}}
    nav = POLICY_DIR / "diffdrive_nav.pt"
    nav_digest = load_policy(nav.with_suffix("")).name if nav.is_file() else None
    for stem in stems:
        policy = load_policy(stem)
        name = f"{Path(stem).name} ({policy.meta.get('algorithm', '?')})"
        if policy.name == nav_digest and Path(stem).name != "diffdrive_nav":
            name += " shipped"
        rows, parts = {}, []
        with resolve(progress).task(f"{name} tasks", total=n_tasks, unit="tasks") as task:
            for world, n, label in zip(worlds, share, HELD_OUT_MAPS, strict=True):
                if n == 0:
                    continue
                rng = np.random.default_rng([seed, len(parts)])
                sampler = TaskSampler([world.raw], clearance=world.robot_radius + 0.15,
                                      max_distance=10.0)
                starts, goals, _ = sampler.sample(n, rng)
                sim = DiffDriveSim([world.raw], n, robot_for(world), task=FLIGHT_TASK)
                res = fly(sim, policy.act, starts, goals, rng, on_ended=task.update)
                rows[label] = res.summary()
                parts.append(res)
        outcome = np.concatenate([p.outcome for p in parts])
        merged = type(parts[0])(outcome, np.concatenate([p.time for p in parts]),
                                np.concatenate([p.path_length for p in parts]),
                                np.concatenate([p.straight for p in parts]))
        out["agents"][name] = {"policy": shown_path(stem), "all": merged.summary(),
                               "per_map": rows}
    return out


def fly_paths(world: IndoorWorld, policy, paths: list[np.ndarray], rng: np.random.Generator,
              headings: np.ndarray | None = None, record: bool = False):
    """Fly the agent along each path (waypoints (p, 2), start first) with the executive."""
    sim = make_sim_factory(world, FLIGHT_TASK)(len(paths))
    return EXECUTIVE.run(sim, policy, paths, rng=rng, record=record, headings=headings)


def _queries(world: IndoorWorld, n: int, min_distance: float, rng) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    diag = float(math.hypot(world.raw.width, world.raw.height))
    sampler = TaskSampler([world.raw], clearance=world.robot_radius + 0.15,
                          min_distance=min_distance, max_distance=diag)
    starts, goals, _ = sampler.sample(n, rng)
    # nodes and queries live in the inflated map's free space
    free = world.checker.points_free(starts) & world.checker.points_free(goals)
    if not free.all():  # pragma: no cover - the clearance already implies it
        raise NoPathError("could not draw free queries")
    return starts, goals


def build_roadmaps(world: IndoorWorld, policy, config: RLPlannerConfig, nodes: int,
                   distance: float, seed: int, progress=None, lazy: bool = False,
                   sampler: NodeSampler | None = None):
    """PRM-SL and PRM-RL roadmaps on the same nodes; returns both, the RL planner and stats.

    ``lazy``: the PRM-RL roadmap is geometric (a :class:`cargo_prm.lazy.LazyRoadmap`), its
    edges validated by the queries (its stats then count the validated candidates only).
    ``sampler``: how the nodes are drawn (default uniform: :meth:`Roadmap.build`'s nodes;
    ``bridge``: :class:`cargo_prm.sampling.NodeSampler`'s mix, seeded by ``seed``)."""
    from cargo_prm.roadmap import Roadmap

    sampler = sampler or NodeSampler()
    meta_sl = {**world.meta(), "sampler": sampler.describe()}
    t0 = time.perf_counter()
    if sampler.kind == "uniform":
        node_xy = None
        sl = Roadmap.build(world.space, world.planner, nodes, connection_distance=distance,
                           seed=seed, meta=meta_sl)
    else:
        node_xy, _ = sampler.sample(world.space, world.checker, nodes,
                                    np.random.default_rng(seed))
        sl = Roadmap.from_nodes(world.space, world.planner, node_xy,
                                connection_distance=distance, meta=meta_sl)
    t_sl = time.perf_counter() - t0
    planner = make_rl_planner(world, policy, config)
    t1 = time.perf_counter()
    meta = {**meta_sl, "policy": policy.name}
    if lazy:
        from cargo_prm.lazy import DeferredPlanner, LazyRoadmap
        if node_xy is None:
            rl = LazyRoadmap.build(world.space, planner, nodes, estimate=lazy_estimate(world),
                                   connection_distance=distance, seed=seed, meta=meta,
                                   progress=progress)
        else:
            rl = LazyRoadmap.unvalidated(Roadmap.from_nodes(
                world.space, DeferredPlanner(planner, lazy_estimate(world)), node_xy,
                connection_distance=distance, meta=meta, progress=progress))
        return sl, rl, planner, {"prm-sl": _stats(sl, t_sl), "lazy_geometric_s":
                                 time.perf_counter() - t1}
    if node_xy is None:
        rl = Roadmap.build(world.space, planner, nodes, connection_distance=distance, seed=seed,
                           meta=meta, progress=progress)
    else:
        rl = Roadmap.from_nodes(world.space, planner, node_xy, connection_distance=distance,
                                meta=meta, progress=progress)
    t_rl = time.perf_counter() - t1
    stats = {}
    for name, rm, secs in (("prm-sl", sl, t_sl), ("prm-rl", rl, t_rl)):
        cand = int(rm.stats["candidates"])
        stats[name] = {"nodes": rm.n_nodes, "edges": rm.n_edges, "candidates": cand,
                       "kept_share": rm.n_edges / cand if cand else 0.0, "build_s": secs,
                       "directed": rm.directed}
    stats["prm-rl"]["rollout_steps"] = planner.rollout_steps
    stats["prm-rl"]["validation"] = "eager"
    # candidate pairs are undirected for PRM-SL and directed (twice as many) for PRM-RL:
    # the edges per node pair compare like with like
    stats["prm-rl"]["edges_per_sl_edge"] = (rl.n_edges / 2) / max(sl.n_edges, 1)
    return sl, rl, planner, stats


def lazy_estimate(world: IndoorWorld):
    """The lazy office roadmap's edge estimate: the agent's optimistic flight time
    (:func:`indoor.rl_cli.edge_estimate`), candidates restricted to pairs whose straight
    segment is free. Measured: with every pair within 3 m a candidate, a query whose goal the
    agent cannot reach validates edge after edge through walls (several minutes per query on
    6,000 nodes); restricted, PRM-RL on the office offers the agent only PRM-SL's pairs, so
    its edges are a subset of PRM-SL's there (the eager small maps keep every pair)."""
    from indoor.rl_cli import edge_estimate

    return replace(edge_estimate(world), prefilter=True)


def _stats(rm, secs: float) -> dict:
    cand = int(rm.stats["candidates"])
    return {"nodes": rm.n_nodes, "edges": rm.n_edges, "candidates": cand,
            "kept_share": rm.n_edges / cand if cand else 0.0, "build_s": secs,
            "directed": rm.directed}


def lazy_stats(lazy, planner, sl_edges: int, seconds: float) -> dict:
    """Figures of a lazily validated PRM-RL roadmap after its queries: ``candidates`` counts
    the validated candidate edges (the only ones judged), ``build_s`` the geometric build plus
    every query's validation."""
    kept = int(np.count_nonzero(lazy.validated & lazy.ok))
    judged = int(lazy.n_validated)
    return {"nodes": lazy.base.n_nodes, "edges": kept, "candidates": judged,
            "kept_share": kept / judged if judged else 0.0, "build_s": seconds,
            "directed": lazy.base.directed, "validation": "lazy",
            "geometric_candidates": int(lazy.n_candidates),
            "rollout_steps": planner.rollout_steps,
            "edges_per_sl_edge": None}  # judged edges only: no like-for-like ratio


def _summarise(outcome, time_s, length, no_path) -> dict:
    n = len(outcome)
    ok = outcome == 1
    return {"queries": n, "success": float(ok.mean()) if n else 0.0,
            "collisions": int(np.sum(outcome == 2)), "timeouts": int(np.sum(outcome == 3)),
            "no_path": int(no_path),
            "mean_path_length_m": float(length[ok].mean()) if ok.any() else None,
            "mean_time_s": float(time_s[ok].mean()) if ok.any() else None}


def _plan_all(roadmap, planner, starts, goals, label: str, progress=None, estimate=None
              ) -> list[np.ndarray | None]:
    """Waypoints of each query's path (None: no path); a lazy roadmap validates as it goes
    (``estimate``: its optimistic edge verdict)."""
    from cargo_prm.lazy import LazyRoadmap, lazy_query
    from cargo_prm.progress import resolve
    from cargo_prm.query import query

    out = []
    with resolve(progress).task(f"{label} queries", total=len(starts), unit="queries") as task:
        for s, g in zip(starts, goals, strict=True):
            try:
                if isinstance(roadmap, LazyRoadmap):
                    out.append(lazy_query(roadmap, planner, s, g, estimate=estimate).waypoints)
                else:
                    out.append(query(roadmap, planner, s, g).waypoints)
            except NoPathError:
                out.append(None)
            task.update(1)
    return out


def _fly_method(world, policy, paths, headings, seed) -> dict:
    have = [i for i, p in enumerate(paths) if p is not None]
    outcome = np.zeros(len(paths), dtype=np.int64)  # 0 = no path
    time_s, length = np.zeros(len(paths)), np.zeros(len(paths))
    if have:
        res = fly_paths(world, policy, [paths[i] for i in have],
                        np.random.default_rng([seed, 77]), headings=headings[have])
        outcome[have], time_s[have], length[have] = res.outcome, res.time, res.path_length
    return {"outcome": outcome, "time": time_s, "length": length,
            "no_path": len(paths) - len(have)}


def eval_prm(args, progress=None) -> dict:
    """The three methods on long queries per map group; see the module docstring."""
    policy = load_policy(args.policy)
    if args.map:
        groups = {"maps " + ", ".join(shown_path(m) for m in args.map):
                  [Path(m) for m in args.map]}
    else:
        groups = {"office": [scenes_dir() / "indoor/office.yaml"],
                  "env1-3": [scenes_dir() / f"indoor/env{i}.txt" for i in (1, 2, 3)]}
    config = rl_config_from(args)
    result: dict = {"policy": policy.name, "seed": args.seed, "min_distance_m": args.min_distance,
                    "sampler": {"small maps": sampler_from(args, True).describe(),
                                "large maps": sampler_from(args, False).describe()},
                    "rl_planner": {"rollouts": config.n_rollouts, "threshold": config.threshold,
                                   "confidence": config.confidence}, "groups": {}}
    for group, maps in groups.items():
        share = [args.queries // len(maps) + (i < args.queries % len(maps))
                 for i in range(len(maps))]
        per_method = {m: [] for m in ("rl-only", "prm-sl", "prm-rl")}
        roadmap_stats = []
        turns: list[np.ndarray] = []
        for mi, (map_path, n) in enumerate(zip(maps, share, strict=True)):
            world = IndoorWorld.load(map_path)
            small = world.raw.width * world.raw.height < 2000.0
            nodes, distance = SMALL_ROADMAP if small else OFFICE_ROADMAP
            nodes = args.nodes or nodes
            distance = args.connection_distance or distance
            lazy = args.lazy_validation == "all" or (args.lazy_validation == "large"
                                                      and not small)
            t_build = time.perf_counter()
            sl, rl, planner, stats = build_roadmaps(world, policy, config, nodes, distance,
                                                    args.seed, progress=progress, lazy=lazy,
                                                    sampler=sampler_from(args, small))
            rng = np.random.default_rng([args.seed, mi])
            starts, goals = _queries(world, n, args.min_distance, rng)
            headings = rng.uniform(-np.pi, np.pi, n)
            estimate = lazy_estimate(world)
            paths = {"rl-only": [np.stack([s, g]) for s, g in zip(starts, goals, strict=True)],
                     "prm-sl": _plan_all(sl, world.planner, starts, goals, "PRM-SL", progress),
                     "prm-rl": _plan_all(rl, planner, starts, goals, "PRM-RL", progress,
                                         estimate)}
            if lazy:  # the PRM-RL build time is the geometric build plus the validations
                stats["prm-rl"] = lazy_stats(rl, planner, sl.n_edges,
                                             time.perf_counter() - t_build
                                             - stats["prm-sl"]["build_s"])
            stats["map"] = shown_path(map_path)
            roadmap_stats.append(stats)
            for method, p in paths.items():
                per_method[method].append(_fly_method(world, policy, p, headings,
                                                      args.seed + mi))
            turns.extend(path_turns(p) for p in paths["prm-rl"] if p is not None)
            if map_path.name == "env2.txt" and "table2" not in result:
                result["table2"] = _table2(world, policy, sl, rl, planner, args.seed)
        figures: dict = {}
        for method, parts in per_method.items():
            figures[method] = _summarise(np.concatenate([p["outcome"] for p in parts]),
                                         np.concatenate([p["time"] for p in parts]),
                                         np.concatenate([p["length"] for p in parts]),
                                         sum(p["no_path"] for p in parts))
        figures["queries"] = int(sum(share))
        figures["paired_path_ratio"] = paired_path_ratios(per_method)
        all_turns = np.concatenate(turns) if turns else np.empty(0)
        figures["prm-rl_turns"] = {
            "waypoints": int(all_turns.size),
            "max_turn_covered_deg": math.degrees(config.handover.max_turn),
            "share_beyond": float(np.mean(all_turns > config.handover.max_turn))
            if all_turns.size else 0.0,
            "max_deg": math.degrees(float(all_turns.max())) if all_turns.size else None}
        figures["roadmaps"] = {
            m: {"nodes": int(sum(s[m]["nodes"] for s in roadmap_stats)),
                "edges": int(sum(s[m]["edges"] for s in roadmap_stats)),
                "candidates": int(sum(s[m]["candidates"] for s in roadmap_stats)),
                "kept_share": sum(s[m]["edges"] for s in roadmap_stats)
                / max(sum(s[m]["candidates"] for s in roadmap_stats), 1),
                "build_s": float(sum(s[m]["build_s"] for s in roadmap_stats))}
            for m in ("prm-sl", "prm-rl")}
        eager = all(s["prm-rl"].get("validation") == "eager" for s in roadmap_stats)
        figures["roadmaps"]["prm-rl"]["validation"] = "eager" if eager else "lazy"
        figures["roadmaps"]["prm-rl"]["edges_per_sl_edge"] = (
            figures["roadmaps"]["prm-rl"]["edges"] / 2
            / max(figures["roadmaps"]["prm-sl"]["edges"], 1)) if eager else None
        figures["per_map_roadmaps"] = roadmap_stats
        result["groups"][group] = figures
    return result


def path_turns(path: np.ndarray) -> np.ndarray:
    """Turn of a path at each interior waypoint, rad in [0, pi]: the angle between the leg
    arriving there and the leg leaving it."""
    legs = np.diff(np.asarray(path, dtype=float), axis=0)
    if len(legs) < 2:
        return np.empty(0)
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    return np.abs(np.angle(np.exp(1j * np.diff(heading))))


def paired_path_ratios(per_method: dict) -> dict:
    """For each roadmap method: on the queries that both it and the agent alone flew to the
    goal, the mean of (driven path along the roadmap) / (driven path of the agent alone) --
    the DDPG+PRM paper's comparison (it reports the roadmap about 40 % shorter)."""
    def cat(method: str, key: str) -> np.ndarray:
        return np.concatenate([p[key] for p in per_method[method]])

    alone_ok, alone_len = cat("rl-only", "outcome") == 1, cat("rl-only", "length")
    out = {}
    for method in ("prm-sl", "prm-rl"):
        both = alone_ok & (cat(method, "outcome") == 1)
        ratio = cat(method, "length")[both] / alone_len[both]
        out[method] = {"queries": int(both.sum()),
                       "mean_ratio": float(ratio.mean()) if both.any() else None}
    return out


def sampler_from(args, small: bool = False) -> NodeSampler:
    """The node sampler of ``--sampler`` and ``--bridge-share``; without ``--sampler`` the
    map's default: :data:`SMALL_SAMPLER` on the small maps, :data:`OFFICE_SAMPLER` on the
    office-sized ones."""
    kind = getattr(args, "sampler", None)
    share = getattr(args, "bridge_share", None)
    if kind is None:
        default = SMALL_SAMPLER if small else OFFICE_SAMPLER
        return default if share is None or default.kind == "uniform" else \
            replace(default, bridge_share=share)
    if kind == "uniform":
        return NodeSampler()
    return NodeSampler(kind, bridge_share=OFFICE_SAMPLER.bridge_share if share is None
                       else share)


def rl_config_from(args, seed: int | None = None) -> RLPlannerConfig:
    """The PRM-RL planner settings of ``--rollouts``, ``--threshold``, ``--confidence``."""
    confidence = None if args.confidence >= 1.0 else args.confidence
    seed = (getattr(args, "seed", None) or 0) if seed is None else seed
    return RLPlannerConfig(n_rollouts=args.rollouts, threshold=args.threshold,
                           confidence=confidence, seed=seed)


def _table2(world, policy, sl_roadmap, roadmap, planner, seed, runs: int = 100) -> dict:
    """The DDPG+PRM paper's query (3, 3) -> (23, 23): the agent alone, along the PRM-SL path
    (the paper's own PRM + DDPG) and along the PRM-RL path, ``runs`` noisy flights each."""
    from cargo_prm.query import query

    start, goal = np.array(TABLE2_START), np.array(TABLE2_GOAL)
    rng = np.random.default_rng([seed, 2323])
    headings = rng.uniform(-np.pi, np.pi, runs)
    out: dict = {"map": shown_path(world.raw.source), "runs": runs,
                 "start": list(TABLE2_START), "goal": list(TABLE2_GOAL)}
    paths = {"rl-only": np.stack([start, goal])}
    for method, rm, pl in (("prm-sl", sl_roadmap, world.planner), ("prm-rl", roadmap, planner)):
        try:
            paths[method] = query(rm, pl, start, goal).waypoints
        except NoPathError:
            paths[method] = None
    for method, path in paths.items():
        if path is None:
            out[method] = _summarise(np.zeros(runs, dtype=np.int64), np.zeros(runs),
                                     np.zeros(runs), runs)
            continue
        res = fly_paths(world, policy, [path] * runs, np.random.default_rng([seed, 2324]),
                        headings=headings)
        out[method] = _summarise(res.outcome, res.time, res.path_length, 0)
        out[method]["mean_driven_all_m"] = float(res.path_length.mean())
        out[method]["planned_length_m"] = float(np.linalg.norm(np.diff(path, axis=0),
                                                               axis=1).sum())
    for method in ("prm-sl", "prm-rl"):
        a, b = out["rl-only"]["mean_path_length_m"], out[method]["mean_path_length_m"]
        out[f"shortening_{method}"] = None if a is None or b is None else 1.0 - b / a
    return out
