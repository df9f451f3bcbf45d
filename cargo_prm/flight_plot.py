"""The picture of a flown mission (flight.png): top view, along-track height profile and the
load's swing over time.

Frames: ENU metres relative to the mission's home (x east, y north, z up = height above home,
which is on the ground); swing in degrees. Buildings come from an optional
:class:`BuildingsView` (the robot package supplies one for its scene, e.g.
``urban.plot.SceneBuildings``); without one the picture shows the paths alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from cargo_prm.missions import ItemKind, Mission

PLANNED = {"color": "tab:blue", "ls": "--", "lw": 1.4, "zorder": 4}
FLOWN = {"color": "tab:red", "ls": "-", "lw": 3.0, "alpha": 0.55, "zorder": 3}
BELOW = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.3), "fontsize": 8, "frameon": False}


class BuildingsView(Protocol):
    """Buildings around a flight, in ENU metres relative to the mission's home."""

    def footprints(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground triangles (k, 3, 2) of every building and each triangle's building height (k,)
        in metres."""
        ...

    def roof_heights(self, xy: np.ndarray) -> np.ndarray:
        """Height above ground (m) of the highest surface below each of the (n, 2) points (0
        over open ground)."""
        ...


def planned_track(mission: Mission) -> np.ndarray:
    """(p, 3) the path the mission asks for, home first: take-off straight up, the waypoints,
    then the landing straight down (or the return to home and its landing)."""
    enu = mission.to_enu()
    points = [np.zeros(3)]
    for item, pos in zip(mission.items, enu, strict=True):
        if item.kind is ItemKind.TAKEOFF:
            points += [np.array([0.0, 0.0, pos[2]]), pos]
        elif item.kind is ItemKind.LAND:
            points.append(np.array([points[-1][0], points[-1][1], 0.0]))
        elif item.kind is ItemKind.RTL:
            last = points[-1]
            points += [np.array([0.0, 0.0, last[2]]), np.zeros(3)]
        else:
            points.append(pos)
    return np.asarray(points)


def delivery_point(mission: Mission) -> np.ndarray:
    """ENU position (m from home) of the last item that flies somewhere (not land or RTL)."""
    flying = [i for i, it in enumerate(mission.items)
              if it.kind in (ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.HOLD)]
    return mission.to_enu()[flying[-1]] if flying else np.zeros(3)


def _along(track: np.ndarray) -> np.ndarray:
    """Horizontal distance flown along ``track`` (m), starting at 0."""
    if len(track) < 2:
        return np.zeros(len(track))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(track[:, :2], axis=0), axis=1))]


def plot_flight(target: str | Path, mission: Mission, flown: np.ndarray, log: list[dict],
                buildings: BuildingsView | None = None, swing_bound_deg: float = 10.0,
                title: str | None = None) -> None:
    """Write flight.png (atomically): see :func:`flight_figure` for the arguments."""
    from cargo_prm.plotting import check_png_target, save_png

    target = check_png_target(target)
    fig = flight_figure(mission, flown, log, buildings, swing_bound_deg, title)
    save_png(fig, target, tight_box=True)  # legends sit below their axes


def flight_figure(mission: Mission, flown: np.ndarray, log: list[dict],
                  buildings: BuildingsView | None = None, swing_bound_deg: float = 10.0,
                  title: str | None = None):
    """The figure of flight.png: the planned and flown paths from above (over the buildings),
    the height above home along the flown track (with the roofs below it) and the swing over
    simulated time against its bound. Axes in order: top view, profile, swing.

    Args:
        mission: the mission flown (home and items).
        flown: (n, 3) flown positions, ENU metres relative to home.
        log: telemetry rows with ``time_boot_ms`` (ms) and ``swing_deg``.
        buildings: the scene's buildings around home, or None.
        swing_bound_deg: the swing bound drawn over the swing curve (degrees).
        title: picture title (default: mission name, items, distance and largest swing).
    """
    from cargo_prm.plotting import pyplot

    plt = pyplot()
    flown = np.asarray(flown, dtype=float).reshape(-1, 3)
    plan = planned_track(mission)
    fig = plt.figure(figsize=(10, 13), dpi=100)
    grid = fig.add_gridspec(3, 1, height_ratios=[2.6, 1.0, 1.0], hspace=0.6)
    top, side, swing = (fig.add_subplot(grid[i]) for i in range(3))

    # ---- top view
    if buildings is not None:
        from matplotlib.collections import PolyCollection
        from matplotlib.colors import LinearSegmentedColormap

        tris, heights = buildings.footprints()
        if len(tris):
            greys = LinearSegmentedColormap.from_list("roofs", ["0.85", "0.15"])
            polys = PolyCollection(tris, array=heights, cmap=greys, edgecolors="none")
            polys.set_clim(0.0, max(float(heights.max()), 1.0))
            top.add_collection(polys)
            fig.colorbar(polys, ax=top, label="building height [m]", shrink=0.6, pad=0.02)
    top.plot(plan[:, 0], plan[:, 1], marker="o", ms=4, label="planned", **PLANNED)
    if len(flown):
        top.plot(flown[:, 0], flown[:, 1], label="flown", **FLOWN)
    top.plot(0, 0, "o", color="tab:green", ms=9, label="home (take-off)")
    goal = delivery_point(mission)
    top.plot(goal[0], goal[1], "*", color="tab:purple", ms=14, label="delivery point")
    span = np.vstack([plan[:, :2], flown[:, :2]]) if len(flown) else plan[:, :2]
    lo, hi = span.min(axis=0), span.max(axis=0)
    pad = max(float((hi - lo).max()) * 0.08, 20.0)
    top.set_xlim(lo[0] - pad, hi[0] + pad)
    top.set_ylim(lo[1] - pad, hi[1] + pad)
    top.set_aspect("equal")
    top.set_xlabel("east of home [m]")
    top.set_ylabel("north of home [m]")
    top.set_title("from above", fontsize=9)
    top.legend(ncol=4, **{**BELOW, "bbox_to_anchor": (0.5, -0.1)})

    # ---- along-track height profile (of the flown track, the planned one for comparison)
    s_plan = _along(plan)
    if buildings is not None:
        ref = flown if len(flown) > 1 else plan
        s_ref = _along(ref)
        s = np.linspace(0.0, max(float(s_ref[-1]), 1.0), 800)
        xy = np.column_stack([np.interp(s, s_ref, ref[:, k]) for k in (0, 1)])
        side.fill_between(s, 0, buildings.roof_heights(xy), color="0.6", step="mid",
                          label="buildings below the " + ("flown" if len(flown) > 1 else
                                                          "planned") + " track")
    side.plot(s_plan, plan[:, 2], label="planned", **PLANNED)
    if len(flown):
        side.plot(_along(flown), flown[:, 2], label="flown", **FLOWN)
    side.set_ylim(bottom=0)
    side.set_xlabel("horizontal distance along the track [m]")
    side.set_ylabel("height above home [m]")
    side.set_title("height profile (take-off and landing are the vertical legs)", fontsize=9)
    side.legend(ncol=3, **BELOW)

    # ---- swing over time
    max_swing = None  # a vehicle without a load sensor (ArduCopter) reports no swing: NaN rows
    sw = np.array([r.get("swing_deg", np.nan) for r in log], dtype=float)
    if np.isfinite(sw).any():
        t = (np.array([r["time_boot_ms"] for r in log], dtype=float) - log[0]["time_boot_ms"]) / 1e3
        max_swing = float(np.nanmax(sw))
        swing.plot(t, sw, color="tab:orange", label="load swing")
        over = sw > swing_bound_deg
        if over.any():
            swing.fill_between(t, swing_bound_deg, sw, where=over, color="tab:red", alpha=0.3,
                               label="over the bound")
        swing.axhline(swing_bound_deg, color="k", ls="--", lw=0.8,
                      label=f"bound {swing_bound_deg:g} deg")
        swing.set_ylim(0, max(swing_bound_deg, max_swing) * 1.15)
        swing.set_xlabel("simulated time since the first telemetry [s]")
        swing.set_ylabel("swing [deg]")
        swing.legend(ncol=3, **BELOW)
    else:  # nothing to draw: say why instead of an empty axis
        swing.text(0.5, 0.5, "swing not reported by this vehicle" if log else
                   "no telemetry was logged", transform=swing.transAxes, ha="center",
                   va="center", fontsize=11, color="0.3")
        swing.set_xticks([])
        swing.set_yticks([])
    swing.set_title("load swing", fontsize=9)

    flown_m = float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum()) if len(flown) > 1 \
        else 0.0
    fig.suptitle(title or f"{mission.name}: {len(mission.items)} items, {flown_m:.0f} m flown, "
                          + (f"largest swing {max_swing:.1f} deg" if max_swing is not None
                             else "swing not reported"), fontsize=11, y=0.93)
    return fig
