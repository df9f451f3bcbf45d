"""City scenes: meshes loaded with trimesh, in the scene's ENU frame (x east, y north, z up,
metres), with a geodetic origin from a sidecar file.

Sidecar: ``<mesh>.json`` or ``<mesh>.toml`` beside the mesh (same stem). Keys, all optional:

* ``origin``: ``{"lat": deg, "lon": deg, "alt": m AMSL}`` of the scene's (0, 0, 0)
  (default 0, 0, 0);
* ``up``: ``"z"`` or ``"y"``, the mesh's up axis (default ``"y"`` for .glb/.gltf, as glTF
  specifies, else ``"z"``). Y-up meshes map (x, y, z) -> ENU (x, -z, y);
* ``scale``: metres per mesh unit (default 1);
* ``ground_z``: scene z of the ground (default: the lowest vertex);
* ``extent``: ``[[xmin, ymin], [xmax, ymax]]``, the horizontal planning area in scene metres
  (default: the mesh's horizontal bounds);
* ``meshes``: more mesh files (paths relative to the sidecar) merged into the same scene;
* ``name``: a label.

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


@dataclass
class Scene:
    """A scene mesh in ENU metres.

    Attributes:
        vertices: (n, 3) float64.
        faces: (m, 3) int64.
        origin: (lat, lon, alt AMSL) of ENU (0, 0, 0).
        ground_z: z of the ground plane.
        name: label; source: the mesh file(s).
        watertight: every connected part is closed, so inside tests are meaningful.
        extent: (2, 2) horizontal planning area [[xmin, ymin], [xmax, ymax]], or None for the
            mesh's horizontal bounds.
    """

    vertices: np.ndarray
    faces: np.ndarray
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ground_z: float = 0.0
    name: str = ""
    source: str = ""
    watertight: bool = True
    extent: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corner of the mesh."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def planning_extent(self) -> np.ndarray:
        """(2, 2) horizontal area [[xmin, ymin], [xmax, ymax]] where planning happens."""
        return self.bounds[:, :2] if self.extent is None else self.extent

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
            malformed sidecar.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"scene {path} does not exist")
    meta, sidecar = _read_sidecar(path)
    default_up = "y" if path.suffix.lower() in (".glb", ".gltf") else "z"
    up = str(meta.get("up", default_up)).lower()
    if up not in ("y", "z"):
        raise InputError(f"scene sidecar: up must be 'y' or 'z', not {up!r}")
    try:
        scale = float(meta.get("scale", 1.0))
        origin_raw = meta.get("origin", {})
        origin = (float(origin_raw.get("lat", 0.0)), float(origin_raw.get("lon", 0.0)),
                  float(origin_raw.get("alt", 0.0)))
    except (TypeError, ValueError, AttributeError):
        raise InputError(f"scene sidecar {sidecar}: scale and origin lat/lon/alt must be "
                         "numbers") from None
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"scene sidecar {sidecar}: scale must be positive")
    if not (-90 <= origin[0] <= 90 and -180 <= origin[1] <= 180 and np.isfinite(origin[2])):
        raise InputError(f"scene sidecar {sidecar}: origin {origin} is not a valid position")
    files = [path] + [(sidecar.parent if sidecar else path.parent) / str(extra)
                      for extra in meta.get("meshes", [])]
    verts, faces, offset = [], [], 0
    for mesh_file in files:
        v, f = _load_mesh_file(mesh_file, up, scale)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    vertices = np.concatenate(verts)
    all_faces = np.concatenate(faces)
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
    scene = Scene(vertices, all_faces, origin, ground, str(meta.get("name", path.stem)),
                  ", ".join(str(f) for f in files))
    scene.watertight = bool(merged.is_watertight)
    if "extent" in meta:
        try:
            extent = np.asarray(meta["extent"], dtype=float).reshape(2, 2)
        except (TypeError, ValueError):
            raise InputError(f"scene sidecar {sidecar}: extent must be [[xmin, ymin], "
                             "[xmax, ymax]]") from None
        if not (np.all(np.isfinite(extent)) and np.all(extent[1] > extent[0])):
            raise InputError(f"scene sidecar {sidecar}: extent must have xmax > xmin, ymax > ymin")
        scene.extent = extent
    return scene
