"""``QGC WPL 110`` plain-text missions, as Mission Planner and MAVProxy read and write them.

One header line, then one tab-separated row per item: INDEX, CURRENT_WP, COORD_FRAME, COMMAND,
PARAM1..PARAM4, LATITUDE, LONGITUDE, ALTITUDE, AUTOCONTINUE. Row 0 is the home position
(frame 0, altitude above mean sea level); mission items use frame 3 (relative to home).
"""

from __future__ import annotations

import math
from pathlib import Path

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.missions.model import (
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    Home,
    ItemKind,
    Mission,
    MissionItem,
)

HEADER = "QGC WPL 110"


def _row(index: int, current: int, frame: int, command: int, params, lat: float, lon: float,
         alt: float) -> str:
    p = "\t".join(f"{0.0 if math.isnan(v) else v:.8g}" for v in params)
    return f"{index}\t{current}\t{frame}\t{command}\t{p}\t{lat:.10f}\t{lon:.10f}\t{alt:.6f}\t1"


def write_wpl(path: str | Path, mission: Mission) -> None:
    home = mission.home
    lines = [HEADER, _row(0, 1, MAV_FRAME_GLOBAL, ItemKind.WAYPOINT.command, [0, 0, 0, 0],
                          home.lat, home.lon, home.alt_amsl)]
    for index, item in enumerate(mission.items, start=1):
        if item.kind is ItemKind.RTL:
            lines.append(_row(index, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, item.kind.command,
                              [0, 0, 0, 0], 0.0, 0.0, 0.0))
            continue
        if item.kind is ItemKind.WAYPOINT:
            params = [item.hold_s, item.acceptance_radius, 0, 0]
        elif item.kind is ItemKind.HOLD:
            params = [item.hold_s, 0, 0, 0]
        else:
            params = [0, 0, 0, 0]
        lines.append(_row(index, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, item.kind.command, params,
                          item.lat, item.lon, item.alt))
    write_text_atomic(path, "\n".join(lines) + "\n")


def read_wpl(path: str | Path) -> Mission:
    path = Path(path)
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read mission {path} ({exc.__class__.__name__})") from None
    if not lines or not lines[0].startswith("QGC WPL"):
        raise InputError(f"{path} is not a QGC WPL mission (first line must be 'QGC WPL 110')")
    if lines[0].split()[-1] != "110":
        raise InputError(f"{path}: only QGC WPL version 110 is supported, got {lines[0]!r}")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if len(fields) != 12:
            raise InputError(f"{path} line {number}: expected 12 fields, got {len(fields)} "
                             "(truncated file?)")
        try:
            rows.append([int(fields[0]), int(fields[1]), int(fields[2]), int(fields[3]),
                         *(float(v) for v in fields[4:11]), int(fields[11])])
        except ValueError:
            raise InputError(f"{path} line {number}: not a number") from None
    if len(rows) < 2:
        raise InputError(f"{path} has a home row but no mission items")
    try:
        home_row = rows[0]
        home = Home(home_row[8], home_row[9], home_row[10])
        items = [_item(row, home) for row in rows[1:]]
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return Mission(home, tuple(items), path.stem)


def _item(row: list, home: Home) -> MissionItem:
    frame, command = row[2], row[3]
    p1, p2 = row[4], row[5]
    lat, lon, alt = row[8], row[9], row[10]
    kind = ItemKind.from_command(command)
    if kind is ItemKind.RTL:
        return MissionItem(kind, home.lat, home.lon, 0.0)
    if frame in (MAV_FRAME_GLOBAL, 5):
        alt -= home.alt_amsl
    elif frame not in (MAV_FRAME_GLOBAL_RELATIVE_ALT, 6):
        raise InputError(f"item frame {frame} is not supported (0, 3, 5, 6)")
    hold = p1 if kind in (ItemKind.WAYPOINT, ItemKind.HOLD) else 0.0
    accept = p2 if kind is ItemKind.WAYPOINT else 0.0
    return MissionItem(kind, lat, lon, alt, hold_s=hold, acceptance_radius=accept)
