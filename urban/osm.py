"""City scenes from OpenStreetMap: building footprints extruded into closed solids.

Reading: pyosmium (libosmium) assembles every way and multipolygon relation tagged ``building``
or ``building:part`` (any value but ``no``) into areas with their inner rings (courtyards).
Footprints are projected with pyproj into a projected CRS (default: the UTM zone of the area's
centre, WGS84) relative to the origin, repaired with shapely (``make_valid``) and extruded with
trimesh (earcut triangulation) from ``min_height`` to ``height``.

Heights (metres above the ground), by the OpenStreetMap "Simple 3D Buildings" tags:

* ``height`` (numbers with an optional ``m``; ``ft``/``'`` feet and ``"`` inches converted),
  which includes the roof;
* else (``building:levels`` + ``roof:levels``) x ``level_height`` (default 3 m a level);
* else ``default_height`` (10 m).

The base is ``min_height``, else ``building:min_level`` x ``level_height``, else the ground. A
part raised above its estimated height (a ``min_height`` but no ``height``) reaches
``roof:height``, else one level, above its base; an explicit ``height`` at or under
``min_height`` is a mapping error and the part is skipped (counted in the provenance).
Roofs are flat at the full height (``roof:shape`` is ignored): each solid holds the real roof,
so the obstacle is never smaller than the building. A building and its ``building:part``
pieces are both extruded; where they overlap the planner sees their union (its inside test is
exact for overlapping solids, :mod:`urban.inside`).

The scene is written as binary glTF (Y-up, as glTF specifies) with a JSON sidecar: ``origin``,
``crs``, ``up``, the planning ``extent``, provenance (the extract's name and SHA-256, the
options, the counts of each height source) and the ODbL attribution OpenStreetMap data needs.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError

ATTRIBUTION = "Map data (c) OpenStreetMap contributors, https://www.openstreetmap.org/copyright"
LICENSE = ("ODbL-1.0: Open Database License 1.0, https://opendatacommons.org/licenses/odbl/1-0/ "
           "(this scene is a produced work of an OpenStreetMap extract)")
OSM_SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.bz2", ".osm.gz", ".o5m")
BUILDING_KEYS = ("building", "building:part")


@dataclass(frozen=True)
class OsmImportConfig:
    """How footprints become solids (metres).

    Attributes:
        level_height: storey height for ``building:levels`` and ``building:min_level``.
        default_height: height of a building with neither ``height`` nor levels.
        min_area: footprints smaller than this (m^2) are dropped (mapping slivers).
    """

    level_height: float = 3.0
    default_height: float = 10.0
    min_area: float = 1.0

    def __post_init__(self) -> None:
        for name in ("level_height", "default_height"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name.replace('_', '-')} must be a positive number of metres, "
                                 f"got {value}")
        if not (math.isfinite(self.min_area) and self.min_area >= 0):
            raise InputError(f"min-area must be a non-negative number, got {self.min_area}")


@dataclass
class Footprint:
    """One building (or building part) footprint.

    Attributes:
        osm_id: ``w123`` (way) or ``r456`` (relation).
        lonlat: a shapely (Multi)Polygon in WGS84 degrees (x longitude, y latitude).
        height, min_height: metres above the ground; source: ``height``, ``levels`` or
            ``default``.
    """

    osm_id: str
    lonlat: object
    height: float
    min_height: float
    source: str


@dataclass
class ImportSummary:
    buildings: int = 0
    parts: int = 0
    triangles: int = 0
    heights: dict = field(default_factory=lambda: {"height": 0, "levels": 0, "default": 0})
    skipped: dict = field(default_factory=lambda: {"outside_bbox": 0, "too_small": 0,
                                                   "bad_geometry": 0, "min_height_over_height": 0})
    max_height: float = 0.0


_NUMBER = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|metres?|meters?|ft|feet|')?\s*$", re.I)
_FEET_INCHES = re.compile(r"^\s*([0-9]+)\s*'\s*([0-9]+(?:\.[0-9]+)?)\s*\"\s*$")


def parse_length(value: str | None) -> float | None:
    """An OSM length tag in metres (``"12"``, ``"12.5 m"``, ``"40 ft"``, ``"12'6\\""``), or None
    for a missing or unreadable value."""
    if value is None:
        return None
    match = _FEET_INCHES.match(value)
    if match:
        return (float(match.group(1)) * 12 + float(match.group(2))) * 0.0254
    match = _NUMBER.match(value)
    if not match:
        return None
    number = float(match.group(1).replace(",", "."))
    unit = (match.group(2) or "m").lower()
    return number * 0.3048 if unit in ("ft", "feet", "'") else number


def _levels(value: str | None) -> float | None:
    try:
        levels = float(value) if value is not None else None
    except ValueError:
        return None
    return levels if levels is not None and math.isfinite(levels) and levels >= 0 else None


def building_heights(tags: dict, config: OsmImportConfig) -> tuple[float, float, str]:
    """(min_height, height, source) in metres above the ground for a building's tags."""
    height = parse_length(tags.get("height"))
    source = "height"
    if height is None or height <= 0:
        levels = _levels(tags.get("building:levels"))
        if levels is not None and levels > 0:
            roof = _levels(tags.get("roof:levels")) or 0.0
            height, source = (levels + roof) * config.level_height, "levels"
        else:
            height, source = config.default_height, "default"
    base = parse_length(tags.get("min_height"))
    if base is None:
        min_level = _levels(tags.get("building:min_level"))
        base = min_level * config.level_height if min_level is not None else 0.0
    if base >= height and source != "height":  # a raised part (a spire) without its height
        height = base + (parse_length(tags.get("roof:height")) or config.level_height)
        source = "default"
    return float(base), float(height), source


def read_footprints(path: Path, config: OsmImportConfig,
                    bbox: tuple[float, float, float, float] | None = None,
                    summary: ImportSummary | None = None, progress=None) -> list[Footprint]:
    """Building footprints of an OSM file (any format libosmium reads), those touching ``bbox``
    (S, W, N, E degrees) when given; ``progress`` (:class:`cargo_prm.progress.Progress`) counts
    the areas read."""
    import contextlib

    import osmium
    import shapely
    from shapely.geometry import box

    summary = summary if summary is not None else ImportSummary()
    wkb = osmium.geom.WKBFactory()
    clip = box(bbox[1], bbox[0], bbox[3], bbox[2]) if bbox is not None else None
    out: list[Footprint] = []
    task = progress.task("reading areas", unit="areas") if progress is not None else None

    class Handler(osmium.SimpleHandler):
        def area(self, area) -> None:
            if task is not None:
                task.update(1)
            tags = area.tags
            key = next((k for k in BUILDING_KEYS if k in tags and tags[k] != "no"), None)
            if key is None:
                return
            try:
                geom = shapely.from_wkb(wkb.create_multipolygon(area))
            except Exception:  # libosmium could not build a valid area
                summary.skipped["bad_geometry"] += 1
                return
            if clip is not None and not geom.intersects(clip):
                summary.skipped["outside_bbox"] += 1
                return
            plain = {t.k: t.v for t in tags}
            base, height, source = building_heights(plain, config)
            if base >= height:
                summary.skipped["min_height_over_height"] += 1
                return
            osm_id = f"{'w' if area.from_way() else 'r'}{area.orig_id()}"
            out.append(Footprint(osm_id, geom, height, base, source))
            if key == "building:part":
                summary.parts += 1

    try:
        with task if task is not None else contextlib.nullcontext():
            Handler().apply_file(str(path), locations=True, idx="flex_mem")
    except RuntimeError as exc:
        raise InputError(f"{path} is not a readable OpenStreetMap file ({exc})") from None
    return out


def utm_crs(lat: float, lon: float) -> str:
    """The WGS84 UTM zone holding (lat, lon), as ``EPSG:326zz`` (north) or ``EPSG:327zz``."""
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def _check_defaults(extras: dict, extent: list, vertices: np.ndarray, faces: np.ndarray) -> None:
    """``default_start``/``default_goal`` (scene metres, z up) must lie in the planning extent,
    above the ground and in no building; :class:`InputError` naming the option otherwise."""
    from urban.inside import InsideTest

    inside = None
    for key in ("default_start", "default_goal"):
        if key not in extras:
            continue
        p = np.asarray(extras[key], dtype=float)
        flag = "--" + key.replace("_", "-")
        (x0, y0), (x1, y1) = extent
        if not (np.all(np.isfinite(p)) and x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
            raise InputError(f"{flag} {p[0]:g},{p[1]:g},{p[2]:g} lies outside the scene's "
                             f"extent x {x0:.0f}..{x1:.0f}, y {y0:.0f}..{y1:.0f} m")
        if p[2] <= 0.0:
            raise InputError(f"{flag} {p[0]:g},{p[1]:g},{p[2]:g} is not above the ground "
                             "(z is metres above it)")
        inside = inside or InsideTest(vertices, faces)
        if inside(p[None])[0]:
            raise InputError(f"{flag} {p[0]:g},{p[1]:g},{p[2]:g} is inside a building; pick a "
                             "point in a street or above the roofs")


def _check_crs_over(crs: str, bbox: tuple[float, float, float, float]) -> None:
    """Refuse ``crs`` unless its metres are ground metres over ``bbox`` (S, W, N, E degrees)
    (:func:`cargo_prm.missions.geo.check_crs_area`; the first point is the centre)."""
    from cargo_prm.missions.geo import check_crs_area

    s, w, n, e = bbox
    check_crs_area(crs, [(s + n) / 2, s, s, n, n], [(w + e) / 2, w, e, e, w], "the --bbox")


def _project(geom, transformer, e0: float, n0: float):
    import shapely

    def fn(coords: np.ndarray) -> np.ndarray:
        e, n = transformer.transform(coords[:, 0], coords[:, 1])
        return np.column_stack([np.asarray(e) - e0, np.asarray(n) - n0])

    return shapely.transform(geom, fn)


def extrude(polygons_with_heights, config: OsmImportConfig, summary: ImportSummary,
            progress=None, total: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(shapely polygon in scene metres, min_height, height[, height source]) -> one mesh of
    closed prisms: (n, 3) vertices (x east, y north, z up) and (m, 3) faces. Height sources
    are counted in ``summary.heights`` for the buildings kept (dropped slivers are counted in
    ``summary.skipped``), so the counts add up to ``summary.buildings``."""
    import contextlib

    verts, faces, offset = [], [], 0
    task = (progress.task("extruding", total=total, unit="buildings") if progress is not None
            else contextlib.nullcontext())
    with task:
        for item in polygons_with_heights:
            kept = summary.buildings
            offset = _extrude_one(*item[:3], config, summary, verts, faces, offset)
            if len(item) > 3 and summary.buildings > kept:  # height sources of kept buildings
                summary.heights[item[3]] += 1
            if progress is not None:
                task.update(1)
    if not verts:
        raise InputError("the extract holds no buildings in the chosen area; check --bbox "
                         "(S,W,N,E in degrees) against the extract's area")
    vertices = np.concatenate(verts)
    all_faces = np.concatenate(faces)
    summary.triangles = len(all_faces)
    return vertices, all_faces


def _extrude_one(geom, base: float, height: float, config: OsmImportConfig,
                 summary: ImportSummary, verts: list, faces: list, offset: int) -> int:
    """Extrude one footprint (its polygons) into ``verts``/``faces``; returns the new vertex
    offset."""
    import shapely
    import trimesh

    geom = shapely.make_valid(geom) if not geom.is_valid else geom
    polys = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon"]
    kept = False
    for poly in polys:
        if poly.area < config.min_area:
            continue
        poly = shapely.set_precision(poly, 1e-3)  # mm grid: no slivers from projection
        if poly.is_empty or poly.geom_type != "Polygon" or poly.area < config.min_area:
            continue
        try:
            mesh = trimesh.creation.extrude_polygon(poly, height - base, engine="earcut")
        except Exception:  # a footprint earcut cannot triangulate
            summary.skipped["bad_geometry"] += 1
            continue
        v = np.asarray(mesh.vertices, dtype=float)
        v[:, 2] += base
        verts.append(v)
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        offset += len(v)
        kept = True
    if not kept:
        summary.skipped["too_small"] += 1
        return offset
    summary.buildings += 1
    summary.max_height = max(summary.max_height, height)
    return offset


def _check_bbox(bbox) -> tuple[float, float, float, float] | None:
    if bbox is None:
        return None
    s, w, n, e = (float(v) for v in bbox)
    if not (-90 <= s < n <= 90 and -180 <= w < e <= 180):
        raise InputError(f"--bbox {s},{w},{n},{e} must be S,W,N,E with S < N and W < E in "
                         "degrees")
    return s, w, n, e


def import_osm(source: str | Path, out: str | Path, ground_alt: float,
               bbox: tuple[float, float, float, float] | None = None, crs: str | None = None,
               config: OsmImportConfig | None = None, name: str | None = None,
               extras: dict | None = None, command: str = "",
               log=print, progress=None) -> ImportSummary:
    """Read an OSM extract and write ``out`` (.glb) and its sidecar ``out.json``.

    Args:
        source: .osm.pbf / .osm (any format libosmium reads).
        out: the scene file to write (``.glb``); the sidecar goes beside it.
        ground_alt: the ground's altitude, metres above mean sea level (OSM holds no terrain).
        bbox: (S, W, N, E) degrees: only buildings touching it; default: the whole extract.
        crs: projected CRS of the scene (default: the UTM zone of the centre).
        extras: more sidecar keys (``default_start``, ``default_goal``, ``description``).
        command: the command line, recorded in the provenance.
        progress: a :class:`cargo_prm.progress.Progress` for the reading and extrusion.

    Raises:
        InputError: unreadable extract, a bad bbox, no buildings, or an unwritable output.
    """
    from pyproj import Transformer

    from cargo_prm.missions.geo import parse_crs
    from cargo_prm.outputs import OutputFiles

    source, out = Path(source), Path(out)
    config = config or OsmImportConfig()
    bbox = _check_bbox(bbox)
    if not str(source.name).lower().endswith(OSM_SUFFIXES):
        raise InputError(f"{source} is not an OpenStreetMap extract; use "
                         f"{', '.join(OSM_SUFFIXES)}")
    if not source.is_file():
        raise InputError(f"OpenStreetMap extract {source} does not exist")
    if out.suffix.lower() != ".glb":
        raise InputError(f"scene output {out} must end in .glb")
    outputs = OutputFiles(scene=out, sidecar=out.with_suffix(".json"))  # checked before work
    if not math.isfinite(ground_alt):
        raise InputError("--ground-alt must be a number of metres above mean sea level")
    if crs is not None:  # a bad --crs is refused before the extract is read
        parse_crs(crs)
        if bbox is not None:
            _check_crs_over(crs, bbox)

    summary = ImportSummary()
    log(f"reading   {source} ...")
    footprints = read_footprints(source, config, bbox, summary, progress)
    if not footprints:
        raise InputError(f"{source} holds no buildings"
                         + (" touching the --bbox" if bbox else "")
                         + "; check the extract and --bbox (S,W,N,E in degrees)")
    if bbox is None:
        import shapely

        w, s, e, n = shapely.total_bounds([f.lonlat for f in footprints])
        bbox = (s, w, n, e)
    lat0, lon0 = (bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2
    crs = crs or utm_crs(lat0, lon0)
    _check_crs_over(crs, bbox)
    forward = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    e0, n0 = forward.transform(lon0, lat0)
    log(f"extruding {len(footprints)} footprints in {crs} ...")
    vertices, faces = extrude(((_project(f.lonlat, forward, e0, n0), f.min_height, f.height,
                                f.source) for f in footprints), config, summary, progress,
                              len(footprints))
    corners_e, corners_n = forward.transform([bbox[1], bbox[3], bbox[3], bbox[1]],
                                             [bbox[0], bbox[0], bbox[2], bbox[2]])
    ce, cn = np.asarray(corners_e) - e0, np.asarray(corners_n) - n0
    extent = [[float(max(ce[0], ce[3])), float(max(cn[0], cn[1]))],
              [float(min(ce[1], ce[2])), float(min(cn[2], cn[3]))]]  # inside the bbox
    _check_defaults(extras or {}, extent, vertices, faces)
    sidecar = {
        "name": name or source.name.split(".")[0],
        "description": f"OpenStreetMap buildings of {source.name}, extruded by cargo-prm",
        "origin": {"lat": lat0, "lon": lon0, "alt": float(ground_alt)},
        "crs": crs,
        "up": "y",
        "scale": 1.0,
        "ground_z": 0.0,
        "extent": extent,
        "buildings": summary.buildings,
        "attribution": ATTRIBUTION,
        "license": LICENSE,
        "provenance": {
            "source": source.name,
            "source_sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
            "bbox_swne": list(bbox),
            "tool": "cargo-prm scene from-osm (urban/osm.py)",
            "command": command,
            "config": asdict(config),
            "height_sources": dict(summary.heights),
            "building_parts": summary.parts,
            "skipped": dict(summary.skipped),
            "roofs": "flat at the full height",
        },
    }
    sidecar.update(extras or {})
    import trimesh

    gltf = np.column_stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]])  # ENU -> Y-up
    blob = trimesh.Trimesh(gltf, faces, process=False).export(file_type="glb")
    with outputs:  # the scene and its sidecar appear together or not at all
        outputs.staged("scene").write_bytes(blob)
        outputs.staged("sidecar").write_text(json.dumps(sidecar, indent=2) + "\n",
                                             encoding="utf-8")
        outputs.commit()
    return summary
