"""Pictures of an indoor plan: map, inflation, roadmap and path (PNG, written atomically)."""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np

from cargo_prm.plotting import check_png_target, pyplot, save_png
from cargo_prm.query import Path
from cargo_prm.roadmap import Roadmap
from indoor.occupancy import OccupancyMap


def plot_plan(
    target: str | FilePath,
    raw: OccupancyMap,
    inflated: OccupancyMap,
    roadmap: Roadmap | None = None,
    path: Path | None = None,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    title: str = "",
    trace: np.ndarray | None = None,
) -> None:
    """Draw the map (obstacles black, inflation grey), roadmap edges, nodes, the path and,
    when given, the (T, 2) positions the agent drove (``trace``, metres)."""
    target = check_png_target(target)
    plt = pyplot()
    from matplotlib.collections import LineCollection

    shade = np.where(raw.occupied, 1.0, np.where(inflated.occupied, 0.35, 0.0))
    ox, oy = raw.origin
    extent = (ox, ox + raw.width, oy, oy + raw.height)
    aspect = raw.height / raw.width
    fig, ax = plt.subplots(figsize=(10, max(3.0, 10 * aspect) + 0.6), dpi=110)
    ax.imshow(shade, cmap="gray_r", origin="lower", extent=extent, vmin=0, vmax=1,
              interpolation="nearest")
    if roadmap is not None and roadmap.n_nodes:
        segs = roadmap.nodes[roadmap.edges][:, :, :2]
        ax.add_collection(LineCollection(segs, colors="tab:blue", linewidths=0.3, alpha=0.35))
        ax.plot(roadmap.nodes[:, 0], roadmap.nodes[:, 1], ".", color="tab:blue",
                markersize=1.5 if roadmap.n_nodes > 2000 else 3)
    if path is not None:
        ax.plot(path.waypoints[:, 0], path.waypoints[:, 1], "-o", color="tab:red",
                linewidth=2, markersize=3, label=f"path {path.length:.2f} m")
    if trace is not None and len(trace):
        driven = float(np.linalg.norm(np.diff(trace, axis=0), axis=1).sum())
        ax.plot(trace[:, 0], trace[:, 1], "-", color="tab:orange", linewidth=1.2,
                label=f"agent driven {driven:.2f} m")
    if path is not None or trace is not None:
        ax.legend(loc="upper right", fontsize=8)
    if start is not None:
        ax.plot(*start[:2], "o", color="tab:green", markersize=8)
    if goal is not None:
        ax.plot(*goal[:2], "*", color="tab:red", markersize=12)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    save_png(fig, target)
