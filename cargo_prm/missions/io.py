"""Read and write missions by file extension."""

from __future__ import annotations

from pathlib import Path

from cargo_prm.errors import InputError
from cargo_prm.missions.geojson import read_geojson, write_geojson
from cargo_prm.missions.kml import read_kml, write_kml
from cargo_prm.missions.model import Mission
from cargo_prm.missions.qgc_plan import read_plan, write_plan
from cargo_prm.missions.wpl import read_wpl, write_wpl

FORMATS = {
    ".plan": (read_plan, write_plan),
    ".waypoints": (read_wpl, write_wpl),
    ".txt": (read_wpl, write_wpl),
    ".kml": (read_kml, write_kml),
    ".geojson": (read_geojson, write_geojson),
}


def _format(path: Path) -> tuple:
    try:
        return FORMATS[path.suffix.lower()]
    except KeyError:
        raise InputError(f"mission file {path} has unknown extension {path.suffix!r}; use "
                         f"{', '.join(FORMATS)}") from None


def read_mission(path: str | Path) -> Mission:
    path = Path(path)
    reader, _ = _format(path)
    if not path.is_file():
        raise InputError(f"mission file {path} does not exist")
    return reader(path)


def write_mission(path: str | Path, mission: Mission) -> None:
    path = Path(path)
    _, writer = _format(path)
    writer(path, mission)
