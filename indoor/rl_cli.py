"""PRM-RL commands of ``cargo-prm indoor``: the RL local planner for ``plan``, ``eval-agent``
and ``eval-prm`` (options and handlers; the work is in :mod:`indoor.evaluation`)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from cargo_prm.cli_args import (
    add_quiet_argument,
    non_negative_int,
    positive_float,
    positive_int,
)
from cargo_prm.errors import InputError
from indoor.seeds import PRM_REPORT_SEED, PRM_SELECTION_SEEDS


def unit_fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not (0.0 < value <= 1.0):
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return value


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
    from indoor.evaluation import eval_agents, shipped_policies

    check_writable(args.json)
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
    from indoor.evaluation import eval_prm

    check_writable(args.json)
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
            print(f"roadmap {method}: {b['nodes']} nodes, {b['edges']} of {b['candidates']} "
                  f"candidate edges kept ({b['kept_share']:.1%}), build {b['build_s']:.1f} s")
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
