"""Pictures of an urban plan: building footprints (shaded by height), roadmap and path from
above, and the path's height profile against the buildings beneath it (PNG, atomic)."""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np

from cargo_prm.plotting import check_png_target, pyplot, save_png
from cargo_prm.query import Path
from cargo_prm.roadmap import Roadmap
from urban.collision import UrbanChecker


def _footprints(checker: UrbanChecker):
    """Ground-level cap triangles (k, 3, 2) of every building and the building's height."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    scene = checker.scene
    faces = scene.faces
    n = len(scene.vertices)
    rows = np.repeat(np.arange(len(faces)), 3)
    graph = coo_matrix((np.ones(rows.size), (faces.reshape(-1), rows)),
                       shape=(n, len(faces))).tocsr()
    vertex_graph = graph @ graph.T  # vertices sharing a face
    _, labels = connected_components(vertex_graph, directed=False)
    height = np.zeros(labels.max() + 1)
    np.maximum.at(height, labels, scene.vertices[:, 2] - scene.ground_z)
    tri = scene.vertices[faces]
    bottom = np.all(np.abs(tri[:, :, 2] - scene.ground_z) < 1e-6, axis=1)
    return tri[bottom][:, :, :2], height[labels[faces[bottom, 0]]]


def roof_profile(checker: UrbanChecker, xy: np.ndarray) -> np.ndarray:
    """Height above ground of the highest surface below each (x, y) (0 over the street)."""
    import open3d as o3d

    top = checker.scene.bounds[1, 2] + 10.0
    rays = np.column_stack([xy, np.full(len(xy), top), np.zeros((len(xy), 2)),
                            -np.ones(len(xy))]).astype(np.float32)
    hit = checker._raycast.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    return np.where(np.isfinite(hit), top - hit - checker.scene.ground_z, 0.0)


def plot_urban_plan(target: str | FilePath, checker: UrbanChecker, roadmap: Roadmap | None,
                    path: Path | None, title: str = "", finish: str | None = "land",
                    local_planner: str = "sl", rl_edges: np.ndarray | None = None) -> None:
    """Top view (footprints, roadmap, path) and along-track height profile (m above ground).

    Edges are drawn by how they were validated: PRM-SL edges (a collision-free straight
    segment) thin and blue, PRM-RL edges (flown by the agent in noisy rollouts) coloured by
    their success rate; ``rl_edges`` (E,) bool says which is which (default: every edge is
    of ``local_planner``'s kind). The path's legs are labelled the same way.

    ``finish`` draws the mission's ends in the profile: the vertical take-off from the ground
    below the start, then ``"land"``: the vertical landing at the goal, ``"rtl"``: the return
    along the path reversed (as :mod:`urban.delivery` writes it) and the landing at home; None:
    the path alone.
    """
    target = check_png_target(target)
    plt = pyplot()
    from matplotlib.collections import LineCollection, PolyCollection

    tris, heights = _footprints(checker)
    fig, (top, side) = plt.subplots(2, 1, figsize=(10, 13), dpi=100,
                                    gridspec_kw={"height_ratios": [3, 1]})
    from matplotlib.colors import LinearSegmentedColormap

    greys = LinearSegmentedColormap.from_list("roofs", ["0.82", "0.0"])
    polys = PolyCollection(tris, array=heights, cmap=greys, edgecolors="none")
    polys.set_clim(0.0, max(float(heights.max()), 1.0))
    top.add_collection(polys)
    fig.colorbar(polys, ax=top, label="building height [m]", shrink=0.7)
    if roadmap is not None and roadmap.n_edges:
        segs = roadmap.nodes[roadmap.edges][:, :, :2]
        flown = (np.full(roadmap.n_edges, local_planner == "rl") if rl_edges is None
                 else np.asarray(rl_edges, dtype=bool))
        if (~flown).any():
            top.add_collection(LineCollection(segs[~flown], colors="tab:blue", linewidths=0.1,
                                              alpha=0.12))
            top.plot([], [], color="tab:blue", lw=1,
                     label=f"PRM-SL edges: straight segment checked ({int((~flown).sum())})")
        if flown.any():
            from matplotlib.colors import Normalize

            rl = LineCollection(segs[flown], array=roadmap.success_rate[flown], cmap="RdYlGn",
                                norm=Normalize(0.5, 1.0), linewidths=0.6, alpha=0.8)
            top.add_collection(rl)
            fig.colorbar(rl, ax=top, label="PRM-RL edge success rate (agent's rollouts)",
                         shrink=0.7)
            top.plot([], [], color="tab:green", lw=1,
                     label=f"PRM-RL edges: flown by the agent ({int(flown.sum())})")
    if path is not None:
        kind = "PRM-RL" if local_planner == "rl" else "PRM-SL"
        extra = (f", success {path.success_probability:.3f}" if local_planner == "rl" else "")
        top.plot(path.waypoints[:, 0], path.waypoints[:, 1], "-", color="tab:red", lw=2,
                 label=f"{kind} path {path.length:.0f} m{extra}")
        top.plot(*path.waypoints[0, :2], "o", color="tab:green", ms=8,
                 label="start (take-off)" if finish else "start")
        top.plot(*path.waypoints[-1, :2], "*", color="tab:red", ms=14,
                 label="goal (landing)" if finish == "land" else "goal")
        top.legend(loc="upper left", fontsize=8)
        # height profile along the path
        legs = np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1)
        s_nodes = np.r_[0, np.cumsum(legs)]
        s = np.linspace(0, s_nodes[-1], 800)
        xyz = np.column_stack([np.interp(s, s_nodes, path.waypoints[:, k]) for k in range(3)])
        roofs = roof_profile(checker, xyz[:, :2])
        g = checker.scene.ground_z
        side.fill_between(s, 0, roofs, color="0.6", step="mid", label="buildings below")
        side.plot(s, xyz[:, 2] - g, color="tab:red", label="quadrotor (planned path)")
        side.plot(s, xyz[:, 2] - g - checker.vehicle.cable_length, color="tab:orange", lw=0.8,
                  label="load")
        h0, h1 = path.waypoints[0, 2] - g, path.waypoints[-1, 2] - g
        if finish is not None:
            side.plot([0, 0], [0, h0], color="tab:green", ls="--", lw=1.5,
                      label=f"take-off {h0:.0f} m")
        if finish == "land":
            side.plot([s[-1], s[-1]], [h1, 0], color="tab:purple", ls="--", lw=1.5,
                      label=f"landing at the goal from {h1:.0f} m")
        elif finish == "rtl":  # urban.delivery flies the path reversed, then lands at home
            end = s_nodes[-1]
            back_s = np.r_[end + (end - s_nodes[::-1]), 2 * end]
            back_h = np.r_[path.waypoints[::-1, 2] - g, 0.0]
            side.fill_between(2 * end - s, 0, roofs, color="0.6", step="mid")  # same roofs
            side.plot(back_s, back_h, color="tab:purple", ls="--", lw=1.5,
                      label="return to launch along the path reversed, landing at home")
            side.axvline(end, color="0.4", lw=0.6, ls=":")
        band = checker.band
        side.axhspan(band.min_height, band.max_height, color="tab:green", alpha=0.06,
                     label="altitude band")
        side.set_xlabel("distance along path [m]")
        side.set_ylabel("height above ground [m]")
        side.set_ylim(bottom=0)
        side.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    lo, hi = checker.scene.planning_extent
    top.set_xlim(lo[0], hi[0])
    top.set_ylim(lo[1], hi[1])
    top.set_aspect("equal")
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_title(title, fontsize=9)
    save_png(fig, target)


class SceneBuildings:
    """A scene's buildings in ENU metres relative to a mission's home (for flight.png).

    Args:
        checker: the scene's checker (its mesh and Open3D ray caster).
        home: WGS84 latitude, longitude (degrees) and altitude AMSL (m) of the mission's home.
    """

    def __init__(self, checker: UrbanChecker, home: tuple[float, float, float]) -> None:
        from cargo_prm.missions.geo import geodetic_to_enu

        self.checker = checker
        self.offset = np.asarray(geodetic_to_enu(home[0], home[1], home[2],
                                                 *checker.scene.origin)).reshape(-1)[:2]

    def footprints(self) -> tuple[np.ndarray, np.ndarray]:
        tris, heights = _footprints(self.checker)
        return tris - self.offset, heights

    def roof_heights(self, xy: np.ndarray) -> np.ndarray:
        return roof_profile(self.checker, np.asarray(xy, dtype=float) + self.offset)


def scene_buildings(scene_path: str | FilePath | None, home: tuple[float, float, float]
                    ) -> SceneBuildings:
    """:class:`SceneBuildings` of the scene at ``scene_path`` (default: the shipped downtown)."""
    from urban.world import UrbanWorld

    return SceneBuildings(UrbanWorld.load(scene_path).checker, home)
