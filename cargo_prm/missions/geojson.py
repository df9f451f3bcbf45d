"""GeoJSON missions (RFC 7946): a FeatureCollection with the home Point, the route LineString
and one Point per item.

Positions are [lon, lat, h]. RFC 7946 makes h the height above the WGS 84 ellipsoid, so h is
the altitude above mean sea level (home altitude + relative altitude) converted with the EGM96
geoid (:mod:`cargo_prm.missions.heights`). Where no geoid grid is installed, h stays above mean
sea level and the file says so. Either way the collection's foreign member ``heights`` names
what h is (``"ellipsoidal"`` or ``"amsl"``) and the geoid model used, and ``properties`` carry
each altitude explicitly (``alt_amsl_m`` for home, ``alt_rel_home_m`` for items, plus
``alt_ellipsoid_m`` when converted), which is what the reader uses. A mission's geofence is a
Polygon feature (``role`` ``"geofence"``, exterior ring counter-clockwise as RFC 7946
recommends) with its altitude band above home in ``properties``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.missions.model import Geofence, Home, ItemKind, Mission, MissionItem


def _heights(mission: Mission) -> tuple[np.ndarray, np.ndarray | None, dict]:
    """(AMSL of home then each item, ellipsoidal heights or None, the ``heights`` member)."""
    from cargo_prm.missions.heights import default_geoid

    home = mission.home
    lat = np.array([home.lat] + [it.lat for it in mission.items])
    lon = np.array([home.lon] + [it.lon for it in mission.items])
    amsl = np.array([home.alt_amsl] + [home.alt_amsl + it.alt for it in mission.items])
    geoid = default_geoid()
    if geoid is None:
        return amsl, None, {
            "coordinates": "amsl",
            "note": "third coordinate is metres above mean sea level, not the WGS 84 "
                    "ellipsoidal height RFC 7946 specifies: no EGM96 geoid grid was found "
                    "(install Debian's proj-data)"}
    return amsl, geoid.amsl_to_ellipsoidal(lat, lon, amsl), {
        "coordinates": "ellipsoidal",
        "note": "third coordinate is metres above the WGS 84 ellipsoid (RFC 7946): altitude "
                "above mean sea level plus the geoid undulation",
        "geoid": geoid.describe()}


def to_geojson_dict(mission: Mission) -> dict:
    home = mission.home
    amsl, ell, heights = _heights(mission)
    h = amsl if ell is None else ell
    home_props = {"role": "home", "alt_amsl_m": home.alt_amsl}
    if ell is not None:
        home_props["alt_ellipsoid_m"] = float(ell[0])
    features = [{
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [home.lon, home.lat, float(h[0])]},
        "properties": home_props,
    }, {
        "type": "Feature",
        "geometry": {"type": "LineString",
                     "coordinates": [[it.lon, it.lat, float(h[i])]
                                     for i, it in enumerate(mission.items, start=1)]},
        "properties": {"role": "route", "name": mission.name},
    }]
    for index, item in enumerate(mission.items, start=1):
        props = {"role": "item", "index": index, "kind": item.kind.value,
                 "command": item.kind.command, "alt_rel_home_m": item.alt,
                 "alt_amsl_m": float(amsl[index]), "hold_s": item.hold_s,
                 "acceptance_radius_m": item.acceptance_radius}
        if ell is not None:
            props["alt_ellipsoid_m"] = float(ell[index])
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [item.lon, item.lat, float(h[index])]},
            "properties": props,
        })
    if mission.fence is not None:
        for poly in mission.fence.polygons:
            ring = [[lon, lat] for lat, lon in poly]
            features.append({
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]},
                "properties": {"role": "geofence", "inclusion": True,
                               "min_alt_rel_home_m": mission.fence.min_alt,
                               "max_alt_rel_home_m": mission.fence.max_alt},
            })
    return {"type": "FeatureCollection", "name": mission.name, "heights": heights,
            "features": features}


def write_geojson(path: str | Path, mission: Mission) -> None:
    write_text_atomic(path, json.dumps(to_geojson_dict(mission), indent=2) + "\n")


def _ellipsoidal_home(path: Path, lat: float, lon: float, coordinates) -> float:
    """A home without ``alt_amsl_m``: its third coordinate is metres above the WGS 84
    ellipsoid (RFC 7946), turned back into AMSL through the geoid."""
    from cargo_prm.missions.heights import default_geoid

    if len(coordinates) < 3:
        raise InputError(f"{path}: the home feature has neither an alt_amsl_m property nor a "
                         "height coordinate; add alt_amsl_m (metres above mean sea level)")
    geoid = default_geoid()
    if geoid is None:
        raise InputError(f"{path}: the home feature has no alt_amsl_m property and its height "
                         "is ellipsoidal (RFC 7946), but no EGM96 geoid grid is installed to "
                         "convert it; add alt_amsl_m or install the grid (see "
                         "cargo_prm/missions/heights.py)")
    return float(geoid.ellipsoidal_to_amsl(lat, lon, float(coordinates[2]))[0])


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
        lon, lat = homes[0]["geometry"]["coordinates"][:2]
        props = homes[0]["properties"]
        if "alt_amsl_m" in props:
            alt = props["alt_amsl_m"]
        elif doc.get("heights", {}).get("coordinates") == "amsl":
            alt = homes[0]["geometry"]["coordinates"][2]
        else:
            alt = _ellipsoidal_home(path, float(lat), float(lon),
                                    homes[0]["geometry"]["coordinates"])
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
        fences = [f for f in features if f["properties"].get("role") == "geofence"]
        fence = None
        if fences:
            props = fences[0]["properties"]
            fence = Geofence(tuple(tuple((float(p[1]), float(p[0]))
                                         for p in f["geometry"]["coordinates"][0][:-1])
                                   for f in fences),
                             props.get("min_alt_rel_home_m"), props.get("max_alt_rel_home_m"))
    except InputError as exc:  # from the model (a bad fence, an item): name the file
        text = str(exc)
        raise InputError(text if text.startswith(str(path)) else f"{path}: {text}") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise InputError(f"{path} is malformed mission GeoJSON ({exc.__class__.__name__}: "
                         f"{exc})") from None
    return Mission(home, tuple(items), str(doc.get("name", path.stem)), fence)
