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
    robot_radius: float | None = None,
    trace: np.ndarray | None = None,
) -> None:
    """Draw the map (occupied cells black, cells added by the inflation grey), roadmap edges,
    nodes, the path, start and goal, with a legend below the map that names each of them
    (``robot_radius`` in metres, for the inflation's entry), and, when given, the (T, 2)
    positions the agent drove (``trace``, metres)."""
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
    from matplotlib.patches import Patch

    handles = [Patch(facecolor="black", label="occupied cell (the map)")]
    inflation = "inflation" + (f" by the robot radius {robot_radius:g} m, in whole cells"
                               if robot_radius is not None else "") + " (no-go for its centre)"
    if np.any(inflated.occupied & ~raw.occupied):
        handles.append(Patch(facecolor=str(1 - 0.35), edgecolor="0.5", label=inflation))
    handles.append(Patch(facecolor="white", edgecolor="0.5", label="free cell"))
    if roadmap is not None and roadmap.n_nodes:
        segs = roadmap.nodes[roadmap.edges][:, :, :2]
        ax.add_collection(LineCollection(segs, colors="tab:blue", linewidths=0.3, alpha=0.35,
                                         label=f"roadmap edges ({roadmap.n_edges})"))
        ax.plot(roadmap.nodes[:, 0], roadmap.nodes[:, 1], ".", color="tab:blue",
                markersize=1.5 if roadmap.n_nodes > 2000 else 3,
                label=f"roadmap nodes ({roadmap.n_nodes})")
    if path is not None:
        ax.plot(path.waypoints[:, 0], path.waypoints[:, 1], "-o", color="tab:red",
                linewidth=2, markersize=3, label=f"path {path.length:.2f} m")
    if trace is not None and len(trace):
        driven = float(np.linalg.norm(np.diff(trace, axis=0), axis=1).sum())
        ax.plot(trace[:, 0], trace[:, 1], "-", color="tab:orange", linewidth=1.2,
                label=f"agent driven {driven:.2f} m")
    if start is not None:
        ax.plot(*start[:2], "o", color="tab:green", markersize=9, markeredgecolor="k",
                label=f"start ({start[0]:g}, {start[1]:g})", linestyle="none")
    if goal is not None:
        ax.plot(*goal[:2], "*", color="gold", markersize=14, markeredgecolor="k",
                label=f"goal ({goal[0]:g}, {goal[1]:g})", linestyle="none")
    handles += ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3,
              fontsize=8, frameon=False)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    save_png(fig, target, tight_box=True)
