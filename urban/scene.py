"""City scenes: meshes loaded with trimesh, in the scene frame (x east, y north, z up,
metres), tied to the Earth by a sidecar file.

Sidecar: ``<mesh>.json`` or ``<mesh>.toml`` beside the mesh (same stem). Every key is checked:
an unknown key or a value of the wrong type is a one-line error that names the key and the
accepted ones. Keys:

* ``up`` (required): ``"z"`` or ``"y"``, the mesh's up axis. The loader never guesses: mesh
  formats do not record it (OBJ, STL, PLY and OFF files are written both ways; glTF says Y-up
  but exporters of city models often write Z-up), and a wrong guess lays the city on its side.
  Y-up meshes map (x, y, z) -> scene (x, -z, y). A mesh without a sidecar is refused.
* ``origin``: ``{"lat": deg, "lon": deg, "alt": m AMSL}`` (all three) of the scene's (0, 0, 0).
  Without it the scene can be planned in but not geo-referenced: missions, ``--start-geo`` and
  anything else that needs latitude and longitude are refused. Required with ``crs``.
* ``crs``: an EPSG code (``"EPSG:32635"`` or ``32635``) or a PROJ string: the mesh's x and y are
  that projected CRS's easting and northing in metres (after ``scale``), and z is height. The
  scene frame is then the grid relative to the origin's grid position, and geodetic coordinates
  come from pyproj (:class:`cargo_prm.missions.geo.ProjectedFrame`). Without ``crs`` the scene
  is a local ENU tangent plane at the origin.
* ``crs_offset``: ``[E, N]``, the CRS coordinates of the mesh's (0, 0) (default: the origin's
  grid position, i.e. the mesh is stored relative to the origin; ``[0, 0]`` for a mesh in
  absolute grid coordinates). The loader shifts the mesh so that the scene's (0, 0) is the
  origin.
* ``scale``: metres per mesh unit (default 1);
* ``ground_z``: scene z of the ground (default: the lowest vertex);
* ``extent``: ``[[xmin, ymin], [xmax, ymax]]``, the horizontal planning area in scene metres
  (default: the mesh's horizontal bounds);
* ``meshes``: more mesh files (paths relative to the sidecar) merged into the same scene;
* ``default_start``, ``default_goal``: ``[x, y, z]`` scene metres;
* ``name``, ``description``, ``attribution``, ``license``: text; ``buildings``: a count;
  ``generator``, ``provenance``: tables describing how the scene was made.

Loaded formats: anything trimesh reads (OBJ, STL, PLY, GLB/GLTF, OFF). Several meshes are
merged into one collision model.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomllib

from cargo_prm.errors import InputError

MESH_SUFFIXES = {".obj", ".stl", ".ply", ".glb", ".gltf", ".off"}


SIDECAR_KEYS = ("up", "origin", "crs", "crs_offset", "scale", "ground_z", "extent", "meshes",
                "default_start", "default_goal", "name", "description", "attribution",
                "license", "buildings", "generator", "provenance")
ORIGIN_KEYS = ("lat", "lon", "alt")


@dataclass
class Scene:
    """A scene mesh in scene metres (x east or grid east, y north or grid north, z up).

    Attributes:
        vertices: (n, 3) float64.
        faces: (m, 3) int64.
        origin: (lat, lon, alt AMSL) of scene (0, 0, 0); (0, 0, 0) when not geo-referenced.
        ground_z: z of the ground plane.
        name: label; source: the mesh file(s).
        watertight: every connected part is closed, so inside tests are meaningful.
        extent: (2, 2) horizontal planning area [[xmin, ymin], [xmax, ymax]], or None for the
            mesh's horizontal bounds.
        crs: the projected CRS the scene's x, y are in (relative to the origin), or None for a
            local ENU tangent plane.
        georeferenced: the sidecar gave an origin.
        meta: the validated sidecar.
    """

    vertices: np.ndarray
    faces: np.ndarray
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ground_z: float = 0.0
    name: str = ""
    source: str = ""
    watertight: bool = True
    extent: np.ndarray | None = None
    crs: str | None = None
    georeferenced: bool = True
    meta: dict = field(default_factory=dict, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corner of the mesh."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def planning_extent(self) -> np.ndarray:
        """(2, 2) horizontal area [[xmin, ymin], [xmax, ymax]] where planning happens."""
        return self.bounds[:, :2] if self.extent is None else self.extent

    def geo_frame(self):
        """The scene frame's tie to WGS84 (:mod:`cargo_prm.missions.geo`); :class:`InputError`
        when the sidecar gave no origin."""
        from cargo_prm.missions.geo import LocalTangentFrame, ProjectedFrame

        if not self.georeferenced:
            raise InputError(f"scene {self.source} is not geo-referenced: add \"origin\": "
                             "{\"lat\": ..., \"lon\": ..., \"alt\": ...} to its sidecar")
        if "frame" not in self._cache:
            self._cache["frame"] = (ProjectedFrame(self.crs, self.origin) if self.crs
                                    else LocalTangentFrame(self.origin))
        return self._cache["frame"]

    def trimesh(self):
        import trimesh

        if "trimesh" not in self._cache:
            self._cache["trimesh"] = trimesh.Trimesh(self.vertices, self.faces, process=False)
        return self._cache["trimesh"]

    def buildings(self) -> list:
        """Connected parts of the mesh (each building), largest first."""
        if "parts" not in self._cache:
            parts = self.trimesh().split(only_watertight=False)
            self._cache["parts"] = sorted(parts, key=lambda m: -m.area)
        return self._cache["parts"]

    def fingerprint(self) -> str:
        import hashlib

        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype=np.int64).tobytes())
        h.update(repr((self.origin, self.ground_z)).encode())
        if self.crs:
            h.update(f"crs={self.crs}".encode())
        return h.hexdigest()[:32]


def _read_sidecar(mesh_path: Path) -> tuple[dict, Path | None]:
    for suffix in (".json", ".toml"):
        candidate = mesh_path.with_suffix(suffix)
        if candidate.is_file():
            try:
                if suffix == ".json":
                    data = json.loads(candidate.read_text(encoding="utf-8"))
                else:
                    data = tomllib.loads(candidate.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError,
                    tomllib.TOMLDecodeError) as exc:
                raise InputError(f"scene sidecar {candidate} is not valid {suffix[1:].upper()} "
                                 f"({exc.__class__.__name__})") from None
            if not isinstance(data, dict):
                raise InputError(f"scene sidecar {candidate} must be a table of settings")
            return data, candidate
    return {}, None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and bool(np.isfinite(value))


def _numbers(meta: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    value = meta[key]
    try:
        arr = np.asarray(value, dtype=float)
        ok = arr.shape == shape and all(_is_number(v) for v in np.ravel(np.asarray(value,
                                                                                    dtype=object)))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        form = {(2,): "[E, N]", (3,): "[x, y, z]", (2, 2): "[[xmin, ymin], [xmax, ymax]]"}[shape]
        raise InputError(f"scene sidecar {where}: {key} must be {form} (finite numbers), "
                         f"not {value!r}")
    return arr


def validate_sidecar(meta: dict, where: str) -> dict:
    """Check a sidecar's keys and types (see the module docstring); returns a normalised copy
    with ``origin`` as a (lat, lon, alt) tuple or None, and numbers as floats.

    Raises:
        InputError: one line naming the offending key and what is accepted.
    """
    unknown = sorted(set(meta) - set(SIDECAR_KEYS))
    if unknown:
        raise InputError(f"scene sidecar {where}: unknown key {unknown[0]!r}; accepted keys: "
                         f"{', '.join(SIDECAR_KEYS)}")
    out = dict(meta)
    if "up" not in meta:
        raise InputError(f"scene sidecar {where}: key 'up' is required (\"z\" or \"y\": the "
                         "mesh's up axis; it is never guessed)")
    up = meta["up"]
    if not isinstance(up, str) or up.lower() not in ("y", "z"):
        raise InputError(f"scene sidecar {where}: up must be \"z\" or \"y\", not {up!r}")
    out["up"] = up.lower()
    if "origin" in meta:
        origin = meta["origin"]
        if not isinstance(origin, dict):
            raise InputError(f"scene sidecar {where}: origin must be a table with keys lat, lon, "
                             f"alt, not {origin!r}")
        bad = sorted(set(origin) - set(ORIGIN_KEYS))
        if bad:
            raise InputError(f"scene sidecar {where}: unknown key 'origin.{bad[0]}'; accepted "
                             "keys: origin.lat (degrees), origin.lon (degrees), origin.alt "
                             "(metres AMSL)")
        for key in ORIGIN_KEYS:
            if key not in origin:
                raise InputError(f"scene sidecar {where}: origin.{key} is missing (origin needs "
                                 "lat, lon in degrees and alt in metres AMSL)")
            if not _is_number(origin[key]):
                raise InputError(f"scene sidecar {where}: origin.{key} must be a number, not "
                                 f"{origin[key]!r}")
        lat, lon, alt = (float(origin[k]) for k in ORIGIN_KEYS)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise InputError(f"scene sidecar {where}: origin ({lat}, {lon}) is not a valid "
                             "latitude, longitude")
        out["origin"] = (lat, lon, alt)
    else:
        out["origin"] = None
    if "crs" in meta:
        crs = meta["crs"]
        if isinstance(crs, bool) or not isinstance(crs, (str, int)):
            raise InputError(f"scene sidecar {where}: crs must be an EPSG code or PROJ string, "
                             f"not {crs!r}")
        if out["origin"] is None:
            raise InputError(f"scene sidecar {where}: crs needs an origin (lat, lon, alt of the "
                             "scene's (0, 0, 0)): add \"origin\" to the sidecar")
        from cargo_prm.missions.geo import check_crs_area

        try:
            check_crs_area(crs, out["origin"][0], out["origin"][1], "the scene origin")
        except InputError as exc:
            raise InputError(f"scene sidecar {where}: {exc}") from None
        out["crs"] = f"EPSG:{crs}" if isinstance(crs, int) else crs
    if "crs_offset" in meta:
        if "crs" not in meta:
            raise InputError(f"scene sidecar {where}: crs_offset needs crs")
        out["crs_offset"] = _numbers(meta, "crs_offset", (2,), where)
    for key in ("scale", "ground_z"):
        if key in meta and not _is_number(meta[key]):
            raise InputError(f"scene sidecar {where}: {key} must be a number, not "
                             f"{meta[key]!r}")
    out["scale"] = float(meta.get("scale", 1.0))
    if not out["scale"] > 0:
        raise InputError(f"scene sidecar {where}: scale must be positive")
    if "extent" in meta:
        extent = _numbers(meta, "extent", (2, 2), where)
        if not np.all(extent[1] > extent[0]):
            raise InputError(f"scene sidecar {where}: extent must have xmax > xmin, ymax > ymin")
        out["extent"] = extent
    for key in ("default_start", "default_goal"):
        if key in meta:
            out[key] = _numbers(meta, key, (3,), where)
    if "meshes" in meta and not (isinstance(meta["meshes"], list)
                                 and all(isinstance(m, str) for m in meta["meshes"])):
        raise InputError(f"scene sidecar {where}: meshes must be a list of file names")
    for key in ("name", "description", "attribution", "license"):
        if key in meta and not isinstance(meta[key], str):
            raise InputError(f"scene sidecar {where}: {key} must be text, not {meta[key]!r}")
    if "buildings" in meta and (isinstance(meta["buildings"], bool)
                                or not isinstance(meta["buildings"], int)):
        raise InputError(f"scene sidecar {where}: buildings must be a whole number")
    for key in ("generator", "provenance"):
        if key in meta and not isinstance(meta[key], dict):
            raise InputError(f"scene sidecar {where}: {key} must be a table")
    return out


def _load_mesh_file(path: Path, up: str, scale: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"scene {path} has unknown extension {path.suffix!r}; use "
                         f"{', '.join(sorted(MESH_SUFFIXES))}")
    if not path.is_file():
        raise InputError(f"scene mesh {path} does not exist")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on bad files
        raise InputError(f"{path} is not a readable mesh ({exc.__class__.__name__})") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=float)
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64)
    if faces.size == 0 or vertices.size == 0:
        raise InputError(f"scene mesh {path} is empty (no triangles)")
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"scene mesh {path} has non-finite vertex coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"scene mesh {path} has faces that index missing vertices")
    vertices = vertices * scale
    if up == "y":
        vertices = np.stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]], axis=1)
    return vertices, faces


def load_scene(path: str | Path) -> Scene:
    """Load a scene mesh and its sidecar; see the module docstring.

    Raises:
        InputError: missing or unreadable files, an empty, degenerate or non-finite mesh, or a
            missing or malformed sidecar.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"scene {path} does not exist")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"scene {path} has unknown extension {path.suffix!r}; use "
                         f"{', '.join(sorted(MESH_SUFFIXES))}")
    raw, sidecar = _read_sidecar(path)
    if sidecar is None:
        raise InputError(f"scene {path} has no sidecar: write {path.with_suffix('.json')} with "
                         "at least \"up\" (\"z\" or \"y\") and, to write missions, \"origin\" "
                         "{\"lat\", \"lon\", \"alt\"}")
    meta = validate_sidecar(raw, str(sidecar))
    up, scale = meta["up"], meta["scale"]
    files = [path] + [sidecar.parent / extra for extra in meta.get("meshes", [])]
    verts, faces, offset = [], [], 0
    for mesh_file in files:
        v, f = _load_mesh_file(mesh_file, up, scale)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    vertices = np.concatenate(verts)
    all_faces = np.concatenate(faces)
    crs = meta.get("crs")
    if crs is not None and "crs_offset" in meta:
        from cargo_prm.missions.geo import ProjectedFrame

        e0, n0 = ProjectedFrame(crs, meta["origin"]).grid_origin
        vertices[:, 0] += meta["crs_offset"][0] - e0
        vertices[:, 1] += meta["crs_offset"][1] - n0
    if crs is not None:  # the CRS's metres must be ground metres over the whole scene
        from cargo_prm.missions.geo import ProjectedFrame, check_crs_area

        lo, hi = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
        corners = np.array([[0, 0, 0], [lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0],
                            [lo[0], hi[1], 0]], dtype=float)
        lat, lon, _ = ProjectedFrame(crs, meta["origin"]).to_geodetic(corners)
        check_crs_area(crs, lat, lon, f"scene {path}")
    tri = vertices[all_faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not np.any(area > 1e-12):
        raise InputError(f"scene mesh {path} is degenerate: all its triangles have zero area")
    all_faces = all_faces[area > 1e-12]
    if np.any(np.ptp(vertices, axis=0)[:2] <= 0):
        raise InputError(f"scene mesh {path} is degenerate: it has no horizontal extent")
    import trimesh

    merged = trimesh.Trimesh(vertices, all_faces, process=False)
    merged.merge_vertices()  # STL and friends repeat vertices per triangle
    vertices = np.asarray(merged.vertices, dtype=float)
    all_faces = np.asarray(merged.faces, dtype=np.int64)
    ground = float(meta.get("ground_z", vertices[:, 2].min()))
    origin = meta["origin"]
    scene = Scene(vertices, all_faces, origin or (0.0, 0.0, 0.0), ground,
                  str(meta.get("name", path.stem)), ", ".join(str(f) for f in files),
                  crs=crs, georeferenced=origin is not None, meta=meta)
    scene.watertight = bool(merged.is_watertight)
    scene.extent = meta.get("extent")
    return scene
