"""Loading occupancy maps from files.

Formats (1 / dark = occupied):

* logical matrix as text or CSV (``.txt``, ``.csv``): rows of 0/1 separated by commas or white
  space, first row = top of the map, as MATLAB's ``binaryOccupancyMap`` takes a logical matrix;
* NumPy ``.npy`` of 0/1 or booleans (top row first, loaded without pickle);
* images (``.png``, ``.pgm``, ``.pbm``, ``.bmp``): a pixel darker than mid-grey is occupied;
* ROS map_server YAML (``.yaml``, ``.yml``): ``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh`` and optional ``mode`` (trinary, scale, raw). Unknown cells
  (between the thresholds) are treated as occupied: the planner does not drive into the unknown.

``resolution`` (metres per cell) and ``origin`` (metres, lower-left corner) default to 1 and
(0, 0) for the formats that do not carry them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError
from indoor.occupancy import OccupancyMap

MATRIX_SUFFIXES = {".txt", ".csv"}
IMAGE_SUFFIXES = {".png", ".pgm", ".pbm", ".bmp"}
YAML_SUFFIXES = {".yaml", ".yml"}
# A drawn or scanned occupancy map has few grey levels: black walls, white floor, map_server's
# unknown grey 205. A photograph has mostly in-between tones. Above these shares of the pixels
# (photo-like tones, or occupied cells) an image map gets a warning.
PHOTO_TONE_SHARE = 0.25
OCCUPIED_SHARE_WARNING = 0.6
MAP_TONES = (0.0, 205.0, 254.0)
TONE_TOLERANCE = 24.0
SUPPORTED = sorted(MATRIX_SUFFIXES | IMAGE_SUFFIXES | YAML_SUFFIXES | {".npy"})


def load_map(
    path: str | Path,
    resolution: float | None = None,
    origin: tuple[float, float] | None = None,
    warn: Callable[[str], None] | None = None,
) -> OccupancyMap:
    """Load an occupancy map; see the module docstring for formats and conventions.

    ``warn`` receives a one-line warning when an image does not look like an occupancy map
    (a photograph's tones, or most cells occupied); the map is loaded all the same.

    Raises:
        InputError: missing file, a folder, unknown extension, or malformed content (one-line
            message).
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"map {path} is a folder, not a map file; give a map file in it "
                         f"({', '.join(SUPPORTED)})")
    if not path.is_file():
        raise InputError(f"map file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        if resolution is not None or origin is not None:
            raise InputError("a ROS map YAML sets its own resolution and origin; drop --resolution")
        return _load_ros_yaml(path, warn)
    res = 1.0 if resolution is None else float(resolution)
    org = (0.0, 0.0) if origin is None else origin
    if suffix in MATRIX_SUFFIXES:
        grid = _load_matrix_text(path)
    elif suffix == ".npy":
        grid = _load_npy(path)
    elif suffix in IMAGE_SUFFIXES:
        gray = _read_gray(path)
        grid = gray < 128
        _warn_if_not_a_map(path, gray, grid, warn)
    else:
        raise InputError(
            f"map {path} has unknown extension {suffix!r}; use one of {', '.join(SUPPORTED)}"
        )
    return OccupancyMap.from_top_down(grid, res, org, str(path))


def _load_matrix_text(path: Path) -> np.ndarray:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read map {path}: {exc.__class__.__name__}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0].strip()
        if not stripped:
            continue
        tokens = stripped.replace(",", " ").replace(";", " ").split()
        if any(t not in ("0", "1") for t in tokens):
            bad = next(t for t in tokens if t not in ("0", "1"))
            raise InputError(f"map {path} line {number}: {bad!r} is not 0 or 1")
        rows.append([t == "1" for t in tokens])
    if not rows:
        raise InputError(f"map {path} is empty: expected rows of 0 and 1")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise InputError(f"map {path} is not rectangular: rows have {sorted(widths)} entries")
    return np.array(rows, dtype=bool)


def _load_npy(path: Path) -> np.ndarray:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"map {path} is not a readable .npy array ({exc.__class__.__name__})") \
            from None
    if data.ndim != 2 or data.size == 0:
        raise InputError(f"map {path} must hold a non-empty 2-D array, got shape {data.shape}")
    if data.dtype != bool:
        if not np.issubdtype(data.dtype, np.number) or not np.isin(data, (0, 1)).all():
            raise InputError(f"map {path} must hold only 0 and 1 (or booleans)")
    return data.astype(bool)


def _read_gray(path: Path, alpha_unknown: bool = False) -> np.ndarray:
    """Image -> float grey levels 0..255 (channel mean, as map_server does); NaN where the
    pixel is transparent and ``alpha_unknown``. Transparent pixels are white otherwise."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            if mode in ("1", "L", "P", "I", "I;16", "F"):
                gray = np.asarray(img.convert("F" if mode.startswith("I") or mode == "F"
                                              else "L"), dtype=float)
                if mode.startswith("I"):
                    gray = gray * (255.0 / max(gray.max(), 1.0)) if gray.max() > 255 else gray
                alpha = None
            else:
                rgba = np.asarray(img.convert("RGBA"), dtype=float)
                gray = rgba[..., :3].mean(axis=2)
                alpha = rgba[..., 3]
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise InputError(f"map {path} is not a readable image ({exc.__class__.__name__})") \
            from None
    if gray.ndim != 2 or gray.size == 0:
        raise InputError(f"map image {path} is empty")
    if alpha is not None:
        transparent = alpha < 128
        gray = np.where(transparent, np.nan if alpha_unknown else 255.0, gray)
    return gray


def _warn_if_not_a_map(path: Path, gray: np.ndarray, occupied: np.ndarray,
                       warn: Callable[[str], None] | None, unknown: np.ndarray | None = None,
                       rule: str = "darker than mid-grey") -> None:
    """Warn when an image map looks like a photograph or is mostly occupied.

    ``occupied``: cells that count as obstacles; ``unknown`` (ROS maps: between the
    thresholds, or transparent) is left out of the occupied share, so a SLAM map that is mostly
    unexplored grey does not warn. ``rule`` says in the message what makes a cell occupied.
    """
    if warn is None:
        return
    known = np.isfinite(gray)
    tones = gray[known]
    if tones.size == 0:
        return
    mapped = known if unknown is None else known & ~unknown
    nearest = np.full(tones.shape, np.inf)
    for tone in MAP_TONES:
        nearest = np.minimum(nearest, np.abs(tones - tone))
    far = nearest > TONE_TOLERANCE
    photo_share = float(far.mean())
    occupied_share = float(occupied[mapped].mean()) if mapped.any() else 0.0
    if photo_share > PHOTO_TONE_SHARE or occupied_share > OCCUPIED_SHARE_WARNING:
        kind = "looks like a photograph, not an occupancy map: " if photo_share > \
            PHOTO_TONE_SHARE else "is mostly occupied: "
        which = "cells" if unknown is None else "known (not unknown) cells"
        warn(f"map {path} {kind}{occupied_share:.0%} of its {which} count as occupied ({rule}) "
             f"and {photo_share:.0%} of its pixels are neither black, white nor unknown grey; "
             "check that it is the map you meant")


def _load_ros_yaml(path: Path, warn: Callable[[str], None] | None = None) -> OccupancyMap:
    import yaml

    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"map {path} is not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(meta, dict):
        raise InputError(f"map {path} must be a ROS map_server YAML mapping")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise InputError(f"map {path} lacks the ROS map_server key(s) {', '.join(missing)}")
    try:
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = int(meta.get("negate", 0))
        occ_t = float(meta.get("occupied_thresh", 0.65))
        free_t = float(meta.get("free_thresh", 0.196))
    except (TypeError, ValueError):
        raise InputError(f"map {path}: resolution, origin, negate and thresholds must be numbers") \
            from None
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in ("trinary", "scale", "raw"):
        raise InputError(f"map {path}: mode must be trinary, scale or raw, not {mode!r}")
    if len(origin) != 3 and len(origin) != 2:
        raise InputError(f"map {path}: origin must be [x, y, yaw]")
    if len(origin) == 3 and not math.isclose(origin[2], 0.0, abs_tol=1e-9):
        raise InputError(f"map {path}: rotated maps (origin yaw {origin[2]}) are not supported; "
                         "rotate the image instead")
    if not 0 <= free_t < occ_t <= 1:
        raise InputError(f"map {path}: need 0 <= free_thresh < occupied_thresh <= 1")
    image_path = Path(str(meta["image"]))
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    if not image_path.is_file():
        raise InputError(f"map {path} names image {image_path}, which does not exist")
    gray = _read_gray(image_path, alpha_unknown=mode != "raw")
    if mode != "raw":
        p = gray / 255.0 if negate else (255.0 - gray) / 255.0
        unknown = ~(p < free_t) & ~(p > occ_t)  # between the thresholds, or transparent (NaN)
        _warn_if_not_a_map(image_path, gray, p > occ_t, warn, unknown=unknown,
                           rule=f"{'lighter' if negate else 'darker'} than the occupied_thresh "
                                f"{occ_t:g}")
    if mode == "raw":
        occupied = ~(gray < free_t * 100.0)  # raw: occupancy percent; 255 = unknown
    else:
        p = gray / 255.0 if negate else (255.0 - gray) / 255.0
        occupied = ~(p < free_t)  # occupied or unknown (NaN compares False -> occupied)
    return OccupancyMap.from_top_down(occupied, resolution, (origin[0], origin[1]), str(path))
