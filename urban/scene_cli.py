"""``cargo-prm scene from-osm``: a city scene (.glb + sidecar) from an OpenStreetMap extract."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from cargo_prm.cli_args import add_quiet_argument, non_negative_float, positive_float, vector


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="scene_command", metavar="SUBCOMMAND",
                                parser_class=type(parser))
    sub.required = True
    osm = sub.add_parser(
        "from-osm", help="extrude the buildings of an OpenStreetMap extract into a scene",
        description="Read building footprints (with courtyards) from an OpenStreetMap extract, "
        "extrude them by their height tags, and write a binary glTF scene with its sidecar "
        "(origin, crs, up, extent, provenance, ODbL attribution).")
    osm.add_argument("extract", type=Path, help="OpenStreetMap file (.osm.pbf, .osm)")
    osm.add_argument("--out", type=Path, required=True, help="required: scene to write "
                     "(.glb); the sidecar .json is written beside it (no default)")
    osm.add_argument("--ground-alt", type=float, required=True,
                     help="required: altitude of the ground, metres above mean sea level "
                     "(OpenStreetMap has no terrain; missions take their home altitude from "
                     "it; no default)")
    osm.add_argument("--bbox", type=vector(4, "S,W,N,E"),
                     help="only buildings touching this box, degrees (default: the whole "
                     "extract)")
    osm.add_argument("--crs", help="projected CRS of the scene, EPSG code or PROJ string "
                     "(default: the UTM zone of the area's centre)")
    osm.add_argument("--level-height", type=positive_float, default=3.0,
                     help="metres per building:levels storey (default 3)")
    osm.add_argument("--default-height", type=positive_float, default=10.0,
                     help="height of a building without height or levels tags (default 10 m)")
    osm.add_argument("--min-area", type=non_negative_float, default=1.0,
                     help="drop footprints smaller than this, m^2 (default 1)")
    osm.add_argument("--name", help="scene name (default: the extract's name)")
    osm.add_argument("--default-start", type=vector(3, "E,N,U"),
                     help="default start recorded in the sidecar, scene metres (default: none)")
    osm.add_argument("--default-goal", type=vector(3, "E,N,U"),
                     help="default goal recorded in the sidecar, scene metres (default: none)")
    add_quiet_argument(osm)
    osm.set_defaults(handler=run_from_osm)


def run_from_osm(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from urban.osm import OsmImportConfig, import_osm

    config = OsmImportConfig(args.level_height, args.default_height, args.min_area)
    extras = {}
    for key in ("default_start", "default_goal"):
        value = getattr(args, key)
        if value is not None:
            extras[key] = [float(v) for v in value]
    parts = ["cargo-prm", "scene", "from-osm", args.extract.name, "--out", args.out.name,
             "--ground-alt", f"{args.ground_alt:g}"]
    if args.bbox is not None:
        parts += ["--bbox", ",".join(f"{v:g}" for v in args.bbox)]
    for flag in ("crs", "name"):
        if getattr(args, flag):
            parts += [f"--{flag}", getattr(args, flag)]
    for flag, default in (("level_height", 3.0), ("default_height", 10.0), ("min_area", 1.0)):
        if getattr(args, flag) != default:
            parts += [f"--{flag.replace('_', '-')}", f"{getattr(args, flag):g}"]
    for key in ("default_start", "default_goal"):
        if key in extras:
            parts.append(f"--{key.replace('_', '-')}=" + ",".join(f"{v:g}" for v in extras[key]))
    command = " ".join(shlex.quote(p) for p in parts)
    summary = import_osm(args.extract, args.out, args.ground_alt,
                         tuple(args.bbox) if args.bbox is not None else None, args.crs,
                         config, args.name, extras, command, progress=progress_of(args))
    h = summary.heights
    skipped = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in summary.skipped.items() if v)
    print(f"buildings {summary.buildings} ({summary.parts} building:part), "
          f"{summary.triangles} triangles, tallest {summary.max_height:.1f} m")
    print(f"heights   {h['height']} from height, {h['levels']} from levels, {h['default']} "
          f"default" + (f"; skipped: {skipped}" if skipped else ""))
    print(f"wrote     {args.out} and {args.out.with_suffix('.json')} (data (c) OpenStreetMap "
          "contributors, ODbL)")
    return 0
