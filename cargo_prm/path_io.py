"""Writing planned paths as CSV or JSON (atomically)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path as FilePath

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.query import Path

AXES = ("x", "y", "z", "w")


def write_path(
    target: str | FilePath, path: Path, *, frame: str, meta: dict | None = None
) -> None:
    """Write ``path`` to ``target`` (``.csv`` or ``.json``, chosen by extension).

    CSV: one row per waypoint, columns ``index, x, y[, z], node_id``. JSON: ``frame`` (a
    sentence naming axes and units), ``waypoints``, ``node_ids``, ``length``, ``cost``,
    ``success_probability`` and ``meta``.
    """
    target = FilePath(target)
    suffix = target.suffix.lower()
    dim = path.waypoints.shape[1]
    axes = AXES[:dim] if dim <= len(AXES) else tuple(f"q{i}" for i in range(dim))
    if suffix == ".csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["index", *axes, "node_id"])
        for i, (point, node) in enumerate(zip(path.waypoints, path.node_ids, strict=True)):
            writer.writerow([i, *(f"{v:.6f}" for v in point), int(node)])
        write_text_atomic(target, buffer.getvalue())
    elif suffix == ".json":
        doc = {
            "frame": frame,
            "axes": list(axes),
            "waypoints": path.waypoints.round(6).tolist(),
            "node_ids": path.node_ids.tolist(),
            "length": round(path.length, 6),
            "cost": round(path.cost, 6),
            "success_probability": path.success_probability,
            "meta": meta or {},
        }
        write_text_atomic(target, json.dumps(doc, indent=2) + "\n")
    else:
        raise InputError(f"path output {target} must end in .csv or .json, not {suffix!r}")
