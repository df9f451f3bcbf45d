"""``cargo-prm mission convert`` and ``cargo-prm mission info``."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="mission_command", metavar="SUBCOMMAND",
                                parser_class=type(parser))
    sub.required = True
    convert = sub.add_parser("convert", help="convert a mission between file formats",
                             description="Convert a mission: .plan, .waypoints/.txt (QGC WPL "
                             "110), .kml, .geojson, chosen by extension.")
    convert.add_argument("input", type=Path)
    convert.add_argument("output", type=Path)
    convert.set_defaults(handler=run_convert)
    info = sub.add_parser("info", help="describe a mission file")
    info.add_argument("file", type=Path)
    info.set_defaults(handler=run_info)


def run_convert(args: argparse.Namespace) -> int:
    from cargo_prm.missions import read_mission, write_mission
    from cargo_prm.missions.io import _format

    _format(args.output)  # refuse an unknown output format before reading anything
    mission = read_mission(args.input)
    write_mission(args.output, mission)
    print(f"wrote {args.output} ({len(mission.items)} items)")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from cargo_prm.missions import read_mission

    mission = read_mission(args.file)
    enu = mission.to_enu()
    legs = np.linalg.norm(np.diff(enu, axis=0), axis=1) if len(enu) > 1 else []
    home = mission.home
    print(f"mission   {args.file} ({mission.name})")
    print(f"home      {home.lat:.7f}, {home.lon:.7f}, {home.alt_amsl:.2f} m AMSL")
    print(f"items     {len(mission.items)}; route {float(np.sum(legs)):.1f} m; altitude "
          f"{min(it.alt for it in mission.items):.1f} to "
          f"{max(it.alt for it in mission.items):.1f} m above home")
    if mission.fence is not None:
        band = ("" if mission.fence.min_alt is None else
                f", {mission.fence.min_alt:g} to {mission.fence.max_alt:g} m above home")
        sizes = ", ".join(str(len(p)) for p in mission.fence.polygons)
        print(f"fence     {len(mission.fence.polygons)} inclusion polygon(s) of {sizes} "
              f"vertices{band}")
    for index, item in enumerate(mission.items, start=1):
        extra = f", hold {item.hold_s:g} s" if item.hold_s > 0 else ""
        print(f"  {index:3d} {item.kind.value:<8} {item.lat:.7f}, {item.lon:.7f}, "
              f"{item.alt:7.2f} m{extra}")
    return 0
