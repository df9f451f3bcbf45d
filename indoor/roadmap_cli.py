"""``cargo-prm roadmap build`` and ``cargo-prm roadmap info``."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="roadmap_command", metavar="SUBCOMMAND",
                                parser_class=type(parser))
    sub.required = True
    build = sub.add_parser("build", help="build a roadmap on a map and save it (.npz)",
                           description="Build a PRM-SL roadmap on an indoor map and save it.")
    from indoor.cli import add_map_arguments, add_roadmap_arguments  # lazy: only for this command

    add_map_arguments(build)
    add_roadmap_arguments(build)
    build.add_argument("--out", type=Path, required=True,
                       help="roadmap file to write (.npz; required)")
    from cargo_prm.cli_args import add_quiet_argument

    add_quiet_argument(build)
    build.set_defaults(handler=run_build)
    info = sub.add_parser("info", help="describe a roadmap file",
                          description="Print a roadmap file's header and graph statistics.")
    info.add_argument("file", type=Path, help="roadmap file (.npz)")
    info.add_argument("--json", action="store_true",
                      help="print JSON instead of text (default: text)")
    info.set_defaults(handler=run_info)


def run_build(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from cargo_prm.errors import InputError
    from cargo_prm.outputs import OutputFiles
    from cargo_prm.roadmap import Roadmap
    from indoor.cli import DEFAULT_NODES, connection_of, rule_text, warn
    from indoor.world import IndoorWorld

    if args.out.suffix.lower() != ".npz":
        raise InputError(f"roadmap file {args.out} must end in .npz")
    outputs = OutputFiles(out=args.out)  # checked before the work
    world = IndoorWorld.load(args.map, args.robot_radius, args.resolution, warn=warn)
    distance, k = connection_of(args)
    nodes, seed = args.nodes or DEFAULT_NODES, args.seed or 0
    print(f"map       {world.raw.source} ({world.raw.cols} x {world.raw.rows} cells, "
          f"{world.raw.resolution:g} m/cell, robot radius {world.robot_radius:g} m)")
    print(f"settings  {nodes} nodes, {rule_text(distance, k)}, seed {seed}; "
          "building ...", flush=True)
    with outputs:
        t0 = time.perf_counter()
        roadmap = Roadmap.build(world.space, world.planner, nodes, connection_distance=distance,
                                k=k, seed=seed, meta=world.meta(), progress=progress_of(args))
        elapsed = time.perf_counter() - t0
        roadmap.save(outputs.staged("out"))
        outputs.commit()
    print(f"built {roadmap.n_nodes} nodes, {roadmap.n_edges} edges in {elapsed * 1e3:.1f} ms; "
          f"wrote {args.out}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from cargo_prm.roadmap import Roadmap

    roadmap = Roadmap.load(args.file)
    info = roadmap.summary()
    info["meta"] = roadmap.meta
    info["space"] = roadmap.space.to_dict()
    if args.json:
        if math.isinf(info["connection_distance"]):
            info["connection_distance"] = None
        print(json.dumps(info, indent=2))
        return 0
    rule = (f"k={info['k']}" if info["k"] is not None
            else f"connection distance {info['connection_distance']:g}")
    print(f"file         {args.file}")
    print(f"nodes        {info['nodes']} ({info['dim']}-D), edges {info['edges']}"
          f"{' (directed)' if info['directed'] else ''}")
    print(f"connection   {rule}, seed {info['seed']}")
    print(f"components   {info['components']} (largest {info['largest_component']} nodes)")
    print(f"mean degree  {info['mean_degree']:.2f}, mean edge cost {info['mean_edge_cost']:.3f}, "
          f"mean success {info['mean_success_rate']:.3f}")
    lo = ", ".join(f"{v:g}" for v in roadmap.space.low)
    hi = ", ".join(f"{v:g}" for v in roadmap.space.high)
    print(f"space        ({lo}) to ({hi})")
    for key, value in roadmap.meta.items():
        print(f"{key:<12} {value}")
    print(f"fingerprint  {info['fingerprint']}")
    return 0
