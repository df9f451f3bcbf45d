"""KML missions: the route as a LineString (altitudeMode relativeToGround) plus one placemark per
item. The home position and each item's kind and parameters travel in ``ExtendedData`` so that a
file this module wrote reads back into the same mission. Coordinates are lon,lat,alt with the
altitude above home (relativeToGround; the same on flat ground)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import escape

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.missions.model import Home, ItemKind, Mission, MissionItem

NS = "http://www.opengis.net/kml/2.2"


def _coord(lon: float, lat: float, alt: float) -> str:
    return f"{lon:.10f},{lat:.10f},{alt:.4f}"


def _data(pairs: dict) -> str:
    body = "".join(f'<Data name="{k}"><value>{escape(str(v))}</value></Data>'
                   for k, v in pairs.items())
    return f"<ExtendedData>{body}</ExtendedData>"


def write_kml(path: str | Path, mission: Mission) -> None:
    home = mission.home
    route = " ".join(_coord(it.lon, it.lat, it.alt) for it in mission.items)
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<kml xmlns="{NS}">',
        "<Document>",
        f"<name>{escape(mission.name)}</name>",
        _data({"home_lat": repr(home.lat), "home_lon": repr(home.lon),
               "home_alt_amsl": repr(home.alt_amsl)}),
        "<Placemark><name>route</name><LineString><tessellate>0</tessellate>"
        f"<altitudeMode>relativeToGround</altitudeMode><coordinates>{route}</coordinates>"
        "</LineString></Placemark>",
    ]
    for index, item in enumerate(mission.items, start=1):
        parts.append(
            f"<Placemark><name>{index} {item.kind.value}</name>"
            + _data({"index": index, "kind": item.kind.value, "command": item.kind.command,
                     "lat": repr(item.lat), "lon": repr(item.lon), "alt": repr(item.alt),
                     "hold_s": repr(item.hold_s),
                     "acceptance_radius": repr(item.acceptance_radius)})
            + "<Point><altitudeMode>relativeToGround</altitudeMode>"
            f"<coordinates>{_coord(item.lon, item.lat, item.alt)}</coordinates></Point>"
            "</Placemark>"
        )
    parts += ["</Document>", "</kml>"]
    write_text_atomic(path, "\n".join(parts) + "\n")


def _extended(element: ET.Element) -> dict:
    out = {}
    ext = element.find(f"{{{NS}}}ExtendedData")
    if ext is not None:
        for data in ext.findall(f"{{{NS}}}Data"):
            value = data.find(f"{{{NS}}}value")
            out[data.get("name")] = "" if value is None else (value.text or "")
    return out


def read_kml(path: str | Path) -> Mission:
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"{path} is not a readable KML file ({exc.__class__.__name__})") \
            from None
    doc = root.find(f"{{{NS}}}Document")
    if doc is None:
        raise InputError(f"{path} has no KML Document")
    meta = _extended(doc)
    try:
        home = Home(float(meta["home_lat"]), float(meta["home_lon"]),
                    float(meta["home_alt_amsl"]))
        items = []
        for placemark in doc.findall(f"{{{NS}}}Placemark"):
            data = _extended(placemark)
            if "kind" not in data:
                continue
            items.append((int(data["index"]), MissionItem(
                ItemKind(data["kind"]), float(data["lat"]), float(data["lon"]),
                float(data["alt"]), hold_s=float(data["hold_s"]),
                acceptance_radius=float(data["acceptance_radius"]))))
    except KeyError as exc:
        raise InputError(f"{path} lacks cargo_prm mission data ({exc}); only KML written by "
                         "cargo-prm can be read back") from None
    except ValueError as exc:
        raise InputError(f"{path} has malformed mission data ({exc})") from None
    items.sort(key=lambda pair: pair[0])
    name_el = doc.find(f"{{{NS}}}name")
    name = name_el.text if name_el is not None and name_el.text else path.stem
    return Mission(home, tuple(item for _, item in items), name)
