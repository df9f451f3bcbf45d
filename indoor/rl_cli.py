"""PRM-RL commands of ``cargo-prm indoor``: the RL local planner for ``plan``, ``eval-agent``
and ``eval-prm`` (options and handlers; the work is in :mod:`indoor.evaluation`)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from cargo_prm.cli_args import (
    add_quiet_argument,
    add_reliability_and_ray_arguments,
    non_negative_int,
    positive_float,
    positive_int,
    unit_fraction,
)
from cargo_prm.errors import InputError
from cargo_prm.sampling import SAMPLERS
from indoor.seeds import PRM_REPORT_SEED, PRM_SELECTION_SEEDS


def confidence_level(text: str) -> float:
    """``--confidence``: a level in [0.5, 1), or exactly 1 for the bare success fraction."""
    message = f"expected a level in [0.5, 1) or 1 (bare success fraction), got {text!r}"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(message) from None
    if not (0.5 <= value < 1.0 or value == 1.0):
        raise argparse.ArgumentTypeError(message)
    return value


def add_rl_arguments(parser: argparse.ArgumentParser) -> None:
    """``--policy``, ``--rollouts``, ``--threshold``, ``--confidence`` (PRM-RL local planner)."""
    from indoor.prm_rl import RLPlannerConfig

    d = RLPlannerConfig()
    parser.add_argument("--policy", type=Path,
                        help="diff-drive policy stem (.pt + .json; default: the shipped "
                             "indoor/policies/diffdrive_edge, the agent trained for "
                             "PRM-RL edges; diffdrive_nav: the 1-10 m agent)")
    parser.add_argument("--rollouts", type=positive_int, default=d.n_rollouts,
                        help=f"noisy rollouts per candidate edge (default {d.n_rollouts})")
    parser.add_argument("--threshold", type=unit_fraction, default=d.threshold,
                        help="keep an edge when the lower confidence bound of its success "
                             f"rate is at least this (default {d.threshold})")
    parser.add_argument("--confidence", type=confidence_level, default=d.confidence,
                        help=f"level in [0.5, 1) of the one-sided Clopper-Pearson bound "
                             f"(default {d.confidence}); 1 = no bound: keep an edge when its "
                             "bare success fraction is at least --threshold")


def check_writable(*targets: Path | None) -> None:
    """Output files must go to existing, writable folders (checked before any work)."""
    for target in targets:
        if target is None:
            continue
        folder = target.parent if str(target.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"cannot write {target}: folder {folder} does not exist")
        if not os.access(folder, os.W_OK):
            raise InputError(f"cannot write {target}: folder {folder} is not writable")


def register(sub) -> None:
    """Add ``eval-agent`` and ``eval-prm`` to the ``indoor`` subcommands."""
    agent = sub.add_parser("eval-agent", help="short-range tasks of the diff-drive agent",
                           description="Fly seeded short-range tasks (1-10 m) on the held-out "
                           "shipped maps (env1-3, office) with each agent; report success, "
                           "collisions, time-outs and path length.")
    agent.add_argument("--policy", type=Path, action="append",
                       help="policy stem; repeat to compare (default: every shipped policy)")
    agent.add_argument("--tasks", type=positive_int, default=1000,
                       help="tasks, spread evenly over the maps (default 1000)")
    agent.add_argument("--seed", type=non_negative_int, default=0,
                       help="task seed (default 0: the README's report seed)")
    agent.add_argument("--json", type=Path, help="write the figures as JSON")
    add_quiet_argument(agent)
    agent.set_defaults(handler=run_eval_agent)

    prm = sub.add_parser("eval-prm", help="RL only vs PRM-SL vs PRM-RL on long queries",
                         description="Random long queries (start and goal at least 20 m "
                         "apart), each flown with noise by the same agent: straight at the "
                         "goal (rl-only), along a PRM-SL path, along a PRM-RL path.")
    prm.add_argument("--map", type=Path, action="append",
                     help="map (repeatable; default: the office map, then env1-3 together)")
    prm.add_argument("--queries", type=positive_int, default=100,
                     help="queries per map group (default 100)")
    prm.add_argument("--seed", type=non_negative_int, default=PRM_REPORT_SEED,
                     help="seed of queries, roadmap nodes and noise (default "
                          f"{PRM_REPORT_SEED}, the report seed; {PRM_SELECTION_SEEDS} chose "
                          "the settings)")
    prm.add_argument("--nodes", type=positive_int, help="roadmap nodes (default per map)")
    prm.add_argument("--connection-distance", type=positive_float,
                     help="roadmap connection distance, m (default per map)")
    prm.add_argument("--min-distance", type=positive_float, default=20.0,
                     help="least start-goal distance, m (default 20)")
    prm.add_argument("--lazy-validation", choices=("large", "all", "none"), default="large",
                     help="validate PRM-RL edges lazily (only those the queries' paths need) "
                          "on large maps (default: the office), on all maps, or on none "
                          "(every candidate edge, eagerly)")
    prm.add_argument("--sampler", choices=SAMPLERS,
                     help="roadmap nodes on every map: uniform in the free space, or bridge "
                          "(a share of them from bridge tests in narrow passages, each with a "
                          "node on either side along the passage's normal; "
                          "cargo_prm.sampling). Default: uniform on the small maps, bridge "
                          "on the office")
    prm.add_argument("--bridge-share", type=unit_fraction,
                     help="share of the nodes drawn by bridge tests (default 0.3)")
    add_rl_arguments(prm)
    prm.add_argument("--json", type=Path, help="write the figures as JSON")
    add_quiet_argument(prm)
    prm.set_defaults(handler=run_eval_prm)


def _write_json(path: Path | None, data: dict) -> None:
    if path is not None:
        from cargo_prm.atomic import write_text_atomic

        write_text_atomic(path, json.dumps(data, indent=2) + "\n")
        print(f"wrote     {path}")


def run_eval_agent(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from cargo_prm.torch_policy import single_thread_torch
    from indoor.evaluation import eval_agents, shipped_policies

    check_writable(args.json)
    single_thread_torch()
    stems = args.policy or shipped_policies()
    if not stems:
        raise InputError("no policy given and none shipped in indoor/policies/")
    table = eval_agents(stems, args.tasks, args.seed, progress=progress_of(args))
    print(f"{'agent':<24} {'success':>8} {'collisions':>10} {'time-outs':>9} "
          f"{'path m':>7} {'straight m':>10} {'time s':>7}")
    for name, row in table["agents"].items():
        s = row["all"]
        print(f"{name:<24} {s['success']:>8.3f} {s['collisions']:>10d} {s['timeouts']:>9d} "
              f"{_f(s['mean_path_length_m']):>7} {_f(s['mean_straight_m']):>10} "
              f"{_f(s['mean_time_s']):>7}")
    _write_json(args.json, table)
    return 0


def _f(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def run_eval_prm(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from cargo_prm.torch_policy import single_thread_torch
    from indoor.evaluation import eval_prm

    check_writable(args.json)
    single_thread_torch()
    result = eval_prm(args, progress=progress_of(args))
    for group, figures in result["groups"].items():
        print(f"== {group}: {figures['queries']} queries, start-goal >= "
              f"{args.min_distance:g} m")
        print(f"{'method':<8} {'success':>8} {'collisions':>10} {'time-outs':>9} "
              f"{'no path':>7} {'path m':>7} {'time s':>7}")
        for method in ("rl-only", "prm-sl", "prm-rl"):
            m = figures[method]
            print(f"{method:<8} {m['success']:>8.3f} {m['collisions']:>10d} "
                  f"{m['timeouts']:>9d} {m['no_path']:>7d} {_f(m['mean_path_length_m']):>7} "
                  f"{_f(m['mean_time_s']):>7}")
        for method in ("prm-sl", "prm-rl"):
            b = figures["roadmaps"][method]
            what = "validated (lazily)" if b.get("validation") == "lazy" else "candidate"
            print(f"roadmap {method}: {b['nodes']} nodes, {b['edges']} of {b['candidates']} "
                  f"{what} edges kept ({b['kept_share']:.1%}), build {b['build_s']:.1f} s")
    if "table2" in result:
        t = result["table2"]
        print(f"== Table II query (3, 3) -> (23, 23) on {t['map']}, {t['runs']} noisy runs each")
        for method in ("rl-only", "prm-sl", "prm-rl"):
            m = t[method]
            print(f"{method:<8} success {m['success']:.3f}, mean path "
                  f"{_f(m['mean_path_length_m'])} m, mean time {_f(m['mean_time_s'])} s, "
                  f"mean driven (all runs) {_f(m.get('mean_driven_all_m'))} m")
        for method in ("prm-sl", "prm-rl"):
            if t.get(f"shortening_{method}") is not None:
                print(f"following the {method} roadmap shortens the driven path by "
                      f"{t[f'shortening_{method}']:.1%}")
    _write_json(args.json, result)
    return 0


# ----------------------------------------------------------------------------- plan: scale
def add_scale_arguments(parser: argparse.ArgumentParser) -> None:
    """``--lazy``/``--eager``, ``--min-reliability``, ``--workers``, ``--ray-address`` of
    ``plan --local-planner rl`` (the core's :mod:`cargo_prm.lazy` and
    :mod:`cargo_prm.sharding`)."""
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--lazy", action="store_true",
                      help="rl: build the roadmap geometrically and roll out only the edges "
                           "the query's best path needs, re-planning around rejected ones; "
                           "verdicts are cached in the --roadmap file (default: --eager)")
    mode.add_argument("--eager", action="store_true",
                      help="rl: validate every candidate edge (default: on)")
    add_reliability_and_ray_arguments(parser, "rl:")


def check_scale_arguments(args: argparse.Namespace) -> None:
    """The scale options go with ``--local-planner rl`` and ``--objective cost``."""
    given = [name for name, on in (("--lazy", args.lazy), ("--eager", args.eager),
                                   ("--min-reliability", args.min_reliability is not None),
                                   ("--workers", args.workers is not None),
                                   ("--ray-address", args.ray_address is not None)) if on]
    if given and args.local_planner != "rl":
        verb = "go" if len(given) > 1 else "goes"
        raise InputError(f"{' and '.join(given)} {verb} with --local-planner rl")
    if args.min_reliability is not None and args.objective != "cost":
        raise InputError("--min-reliability asks for the fastest path above a floor: use it "
                         "with --objective cost")


def edge_estimate(world):
    """Optimistic verdict of an unvalidated edge for the diff-drive agent: success rate 1 and
    the time to the goal radius at the top speed plus three standard deviations of its speed
    noise, at least one control step (no rollout is that fast in practice, so lazy and eager
    queries agree)."""
    from cargo_prm.lazy import EdgeEstimate
    from indoor.prm_rl import ROLLOUT_TASK, robot_for

    robot = robot_for(world)
    return EdgeEstimate(speed=robot.v_max * (1.0 + 3.0 * robot.v_noise),
                        goal_radius=ROLLOUT_TASK.goal_radius, min_cost=robot.dt)


def rl_roadmap(args: argparse.Namespace, world, planner, settings: dict, progress):
    """The PRM-RL roadmap of ``plan``: loaded from ``--roadmap`` with its cached verdicts or
    built (geometrically with ``--lazy``, fully validated otherwise; a loaded roadmap with
    unvalidated edges is completed unless ``--lazy``). ``settings`` holds ``nodes``,
    ``connection_distance``, ``k``, ``seed`` and ``asked`` (the options given). Returns
    ``(lazy roadmap, origin, build seconds)``."""
    import time

    from cargo_prm.lazy import LazyRoadmap, lazy_reuse_or_build

    def build() -> LazyRoadmap:
        from indoor.cli import rule_text

        how = "geometric, edges validated by the queries" if args.lazy else \
            "every candidate edge validated"
        print(f"settings  {settings['nodes']} nodes, "
              f"{rule_text(settings['connection_distance'], settings['k'])}, seed "
              f"{settings['seed']}; building ({how}) ...", flush=True)
        lazy = LazyRoadmap.build(world.space, planner, settings["nodes"],
                                 estimate=edge_estimate(world),
                                 connection_distance=settings["connection_distance"],
                                 k=settings["k"], seed=settings["seed"], meta=world.meta(),
                                 progress=progress)
        if not args.lazy:
            lazy.validate_all(planner, progress)
        return lazy

    lazy, origin, t_build = lazy_reuse_or_build(args.roadmap, planner, settings["asked"],
                                                args.rebuild, build)
    if not args.lazy and not lazy.complete:
        t0 = time.perf_counter()
        done = lazy.validate_all(planner, progress)
        t_build += time.perf_counter() - t0
        origin += f", {done:,} edges validated now"
        if args.roadmap is not None:
            lazy.save(args.roadmap)
    origin += f"; {lazy.n_validated:,} of {lazy.n_candidates:,} candidate edges validated"
    return lazy, origin, t_build


def rl_query(args: argparse.Namespace, world, lazy, planner, start, goal, progress=None):
    """Query the PRM-RL roadmap (validating the edges the path needs, if any are pending),
    print what was validated and keep the new verdicts in ``--roadmap``."""
    from cargo_prm.lazy import QueryStats, lazy_query

    stats = QueryStats()
    try:
        return lazy_query(lazy, planner, start, goal, objective=args.objective,
                          min_reliability=args.min_reliability, estimate=edge_estimate(world),
                          smooth=args.smooth, stats=stats, progress=progress)
    finally:
        print(f"lazy      {stats.rounds} searches, {stats.validated_roadmap_edges} roadmap and "
              f"{stats.validated_attach_edges} start/goal edges validated "
              f"({stats.rejected} rejected); {lazy.n_validated:,} of {lazy.n_candidates:,} "
              "candidate edges validated in all", flush=True)
        if args.roadmap is not None and stats.validated_roadmap_edges:
            lazy.save(args.roadmap)
