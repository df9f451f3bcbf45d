"""GeoJSON missions (RFC 7946): a FeatureCollection with the home Point, the route LineString
and one Point per item. Positions are [lon, lat, alt] with the altitude in metres above mean sea
level (home altitude + relative altitude); ``properties`` carry each item's kind, MAVLink
command, altitude relative to home and parameters."""

from __future__ import annotations

import json
from pathlib import Path

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.missions.model import Home, ItemKind, Mission, MissionItem


def to_geojson_dict(mission: Mission) -> dict:
    home = mission.home
    features = [{
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [home.lon, home.lat, home.alt_amsl]},
        "properties": {"role": "home", "alt_amsl_m": home.alt_amsl},
    }, {
        "type": "Feature",
        "geometry": {"type": "LineString",
                     "coordinates": [[it.lon, it.lat, home.alt_amsl + it.alt]
                                     for it in mission.items]},
        "properties": {"role": "route", "name": mission.name},
    }]
    for index, item in enumerate(mission.items, start=1):
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point",
                         "coordinates": [item.lon, item.lat, home.alt_amsl + item.alt]},
            "properties": {"role": "item", "index": index, "kind": item.kind.value,
                           "command": item.kind.command, "alt_rel_home_m": item.alt,
                           "hold_s": item.hold_s, "acceptance_radius_m": item.acceptance_radius},
        })
    return {"type": "FeatureCollection", "name": mission.name, "features": features}


def write_geojson(path: str | Path, mission: Mission) -> None:
    write_text_atomic(path, json.dumps(to_geojson_dict(mission), indent=2) + "\n")


def read_geojson(path: str | Path) -> Mission:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path} is not readable GeoJSON ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InputError(f"{path} is not a GeoJSON FeatureCollection")
    try:
        features = doc["features"]
        homes = [f for f in features if f["properties"].get("role") == "home"]
        if not homes:
            raise InputError(f"{path} has no home feature (properties.role = \"home\")")
        lon, lat, alt = homes[0]["geometry"]["coordinates"][:3]
        home = Home(float(lat), float(lon), float(alt))
        raw = sorted((f for f in features if f["properties"].get("role") == "item"),
                     key=lambda f: int(f["properties"]["index"]))
        items = []
        for feature in raw:
            props = feature["properties"]
            ilon, ilat = feature["geometry"]["coordinates"][:2]
            items.append(MissionItem(ItemKind(props["kind"]), float(ilat), float(ilon),
                                     float(props["alt_rel_home_m"]),
                                     hold_s=float(props.get("hold_s", 0.0)),
                                     acceptance_radius=float(props.get("acceptance_radius_m",
                                                                       0.0))))
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{path} is malformed mission GeoJSON ({exc.__class__.__name__}: "
                         f"{exc})") from None
    return Mission(home, tuple(items), str(doc.get("name", path.stem)))
