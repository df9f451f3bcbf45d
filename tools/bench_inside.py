"""Inside-building test: cargo_prm's exact winding-number test (urban/inside.py) against
Open3D's ray-parity occupancy on the same points, and how often parity is wrong where buildings
overlap.

    python tools/bench_inside.py [--points N] [--seed S]

Scenes: the shipped downtown (non-overlapping prisms) and the OpenStreetMap Helsinki centre
(buildings and their building:part pieces overlap). Points: uniform in each scene's planning
box from ground to 60 m. Reference for "wrong": the winding test (property-tested exact, see
tests/urban/test_inside.py). "build" is the winding test's construction (orienting each closed
shell; Open3D builds its BVH lazily, inside its first query, so it has no separate figure).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    import open3d as o3d

    from cargo_prm.resources import scenes_dir
    from urban.inside import InsideTest
    from urban.scene import load_scene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    o3d.core.Device("CPU:0")
    print(f"{'scene':<10} {'triangles':>9} {'build':>8} {'winding':>10} {'o3d parity':>11} "
          f"{'ratio':>6} {'inside':>7} {'parity wrong':>13}")
    for name in ("downtown", "helsinki"):
        scene = load_scene(scenes_dir() / "urban" / f"{name}.glb")
        (x0, y0), (x1, y1) = scene.planning_extent
        rng = np.random.default_rng(args.seed)
        pts = np.column_stack([rng.uniform(x0, x1, args.points), rng.uniform(y0, y1, args.points),
                               rng.uniform(scene.ground_z, scene.ground_z + 60, args.points)])
        t0 = time.perf_counter()
        test = InsideTest(scene.vertices, scene.faces)  # orientation per closed shell
        t_build = time.perf_counter() - t0
        rs = o3d.t.geometry.RaycastingScene()
        rs.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                         o3d.core.Tensor(scene.faces.astype(np.uint32)))
        tensor = o3d.core.Tensor(pts.astype(np.float32))
        t0 = time.perf_counter()
        ours = test(pts)
        t_ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        parity = rs.compute_occupancy(tensor).numpy().astype(bool)
        t_o3d = time.perf_counter() - t0
        wrong = int(np.sum(ours != parity))
        print(f"{name:<10} {len(scene.faces):>9} {t_build * 1e3:>6.0f}ms {t_ours * 1e3:>8.0f}ms "
              f"{t_o3d * 1e3:>9.0f}ms "
              f"{t_ours / t_o3d:>5.1f}x {ours.mean():>7.2%} {wrong:>6} ({wrong / len(pts):.2%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
