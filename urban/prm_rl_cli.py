"""The PRM-RL roadmap of ``cargo-prm urban plan --local-planner rl``: lazy or eager validation
(:mod:`cargo_prm.lazy`), edges validated in this process or on Ray workers
(:mod:`cargo_prm.sharding`), verdicts cached in the ``--roadmap`` file.

* ``--validation lazy``: the roadmap is built geometrically (nodes and every candidate pair
  within the connection rule, no rollout); a query rolls out only the unjudged edges of its
  best path (and of the next best paths around them, in the same batch), re-plans around the
  refused ones, and keeps every verdict in the roadmap file. Unvalidated edges count with
  :func:`edge_estimate`, never above a flight time a rollout measures, so a lazy query's
  answer has the cost (or reliability) an eager roadmap's would.
* ``--validation eager``: every candidate edge is rolled out before the query (a loaded
  roadmap with unjudged candidates is completed and saved).
* Default: lazy from :data:`LAZY_FROM_NODES` nodes on, eager below.
"""

from __future__ import annotations

import argparse
import time

from cargo_prm.cli_args import add_reliability_and_ray_arguments
from cargo_prm.errors import InputError

LAZY_FROM_NODES = 1000
PATHS_PER_ROUND = 1  # a lazy round rolls out the best path's unjudged edges only (README:
# on downtown the speculative alternatives of cargo_prm.lazy's default 3 cost more than they save)


def add_rl_scale_arguments(parser: argparse.ArgumentParser) -> None:
    """``--validation``, ``--min-reliability``, ``--workers``, ``--ray-address`` of ``plan``."""
    parser.add_argument("--validation", choices=("lazy", "eager"),
                        help="with rl: lazy, build the roadmap geometrically and roll out only "
                        "the edges the query's best path needs, re-planning around refused "
                        "ones (verdicts kept in --roadmap); eager, roll out every candidate "
                        f"edge first (default: lazy from {LAZY_FROM_NODES} nodes on, else "
                        "eager)")
    add_reliability_and_ray_arguments(parser, "with rl:")


def check_rl_scale_arguments(args: argparse.Namespace) -> None:
    """The scale options go with ``--local-planner rl``; the floor with ``--objective cost``."""
    given = [name for name, on in (("--validation", args.validation is not None),
                                   ("--min-reliability", args.min_reliability is not None),
                                   ("--workers", args.workers is not None),
                                   ("--ray-address", args.ray_address is not None)) if on]
    if given and args.local_planner != "rl":
        raise InputError(f"{', '.join(given)} only apply with --local-planner rl")
    if args.min_reliability is not None and args.objective != "cost":
        raise InputError("--min-reliability asks for the fastest path above a floor: use it "
                         "with --objective cost")


def validation_of(args: argparse.Namespace, nodes: int) -> str:
    """``lazy`` or ``eager``: as asked, else by the roadmap's size."""
    if args.validation is not None:
        return args.validation
    return "lazy" if nodes >= LAZY_FROM_NODES else "eager"


def edge_estimate():
    """Optimistic verdict of an unvalidated urban PRM-RL edge: success rate 1 and
    ``max(length - 2 m, 0) / 5 m/s`` seconds, at least one control step
    (:data:`urban.prm_rl.ESTIMATE_SPEED`: the agent's largest measured edge speed was 4.25
    m/s, ``tools/urban_edge_speed.py``), so not above the mean flight time rollouts measure
    (an empirical bound: the quadrotor's top ground speed seen was 7.4 m/s)."""
    from cargo_prm.lazy import EdgeEstimate
    from urban.prm_rl import ESTIMATE_RADIUS, ESTIMATE_SPEED
    from urban.swingfree import TaskConfig

    return EdgeEstimate(speed=ESTIMATE_SPEED, goal_radius=ESTIMATE_RADIUS,
                        min_cost=TaskConfig().control_dt)


def rl_roadmap(world, planner, settings: dict, validation: str, roadmap_file, rebuild: bool,
               progress=None):
    """The PRM-RL roadmap: loaded from ``roadmap_file`` with its cached verdicts or built
    (geometrically when ``validation`` is ``lazy``, then every candidate rolled out when it is
    ``eager``; a loaded roadmap with unjudged candidates is completed when eager).
    ``settings``: ``nodes``, ``connection_distance``, ``k``, ``seed``, ``asked`` (the options
    given). Returns ``(lazy roadmap, origin, build seconds)``."""
    from cargo_prm.lazy import LazyRoadmap, lazy_reuse_or_build

    def build() -> LazyRoadmap:
        from urban.cli import _rule

        how = "geometric, edges rolled out by the queries" if validation == "lazy" else \
            "every candidate edge rolled out"
        print(f"settings  {settings['nodes']} nodes, "
              f"{_rule(settings['connection_distance'], settings['k'])}, seed "
              f"{settings['seed']}; building ({how}) ...", flush=True)
        lazy = LazyRoadmap.build(world.space, planner, settings["nodes"],
                                 estimate=edge_estimate(),
                                 connection_distance=settings["connection_distance"],
                                 k=settings["k"], seed=settings["seed"], meta=world.meta(),
                                 progress=progress)
        if validation == "eager":
            lazy.validate_all(planner, progress)
        return lazy

    lazy, origin, t_build = lazy_reuse_or_build(roadmap_file, planner, settings["asked"],
                                                rebuild, build)
    if validation == "eager" and not lazy.complete:
        t0 = time.perf_counter()
        done = lazy.validate_all(planner, progress)
        t_build += time.perf_counter() - t0
        origin += f", {done:,} edges rolled out now"
        if roadmap_file is not None:
            lazy.save(roadmap_file)
    origin += (f"; {lazy.n_validated:,} of {lazy.n_candidates:,} candidate edges judged, "
               f"{int((lazy.validated & lazy.ok).sum()):,} kept")
    return lazy, origin, t_build


def rl_query(lazy, planner, start, goal, *, objective: str = "cost",
             min_reliability: float | None = None, smooth: bool = False, roadmap_file=None,
             progress=None, stats=None, quiet: bool = False,
             paths_per_round: int = PATHS_PER_ROUND):
    """Query the PRM-RL roadmap, rolling out the unjudged edges its best paths need; an end
    with fewer than 3 nodes in reach also gets 16 query-time bridge nodes
    (:mod:`cargo_prm.bridges`); prints what was rolled out and keeps the new verdicts in
    ``roadmap_file``."""
    from cargo_prm.bridges import BridgeRule
    from cargo_prm.lazy import QueryStats, lazy_query

    stats = stats if stats is not None else QueryStats()
    t0 = time.perf_counter()
    try:
        return lazy_query(lazy, planner, start, goal, objective=objective,
                          min_reliability=min_reliability, estimate=edge_estimate(),
                          smooth=smooth, stats=stats, progress=progress,
                          paths_per_round=paths_per_round, prefer_judged=True,
                          bridges=BridgeRule())
    finally:
        stats.seconds = time.perf_counter() - t0
        if not quiet:
            bridged = f", {stats.bridge_nodes} bridge nodes" if stats.bridge_nodes else ""
            print(f"lazy      {stats.rounds} searches{bridged}, "
                  f"{stats.validated_roadmap_edges} roadmap "
                  f"and {stats.validated_attach_edges} start/goal edges rolled out "
                  f"({stats.rejected} refused) in {stats.seconds:.1f} s; "
                  f"{lazy.n_validated:,} of {lazy.n_candidates:,} candidate edges judged in "
                  "all", flush=True)
        if roadmap_file is not None and stats.validated_roadmap_edges:
            lazy.save(roadmap_file)
