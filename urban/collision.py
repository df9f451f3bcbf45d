"""Collision checks of the quadrotor-with-load against a city scene.

Configurations are quadrotor positions (ENU metres) with the load hanging straight below. A
configuration is valid when its height above the ground lies in the altitude band, the load
clears the ground, and the vehicle volume (:class:`~urban.vehicle.VehicleVolume`) touches no
building surface and lies inside no building.

* Exact checks use python-fcl against a BVH of the scene: at a pose, a sphere (quadrotor), a
  capsule (cable) and a sphere (load). A straight move a -> b sweeps exactly: a capsule of the
  quadrotor sphere from a to b, a capsule of the load sphere, and the sheet the cable sweeps (a
  parallelogram thickened by the cable radius, an FCL convex prism) - together with the end poses
  this is the whole swept volume, with no gaps between samples. ``fcl.continuousCollide`` is not
  used (it crashes on BVH models).
* FCL on a mesh sees surfaces only, so "inside a building" comes from
  :class:`urban.inside.InsideTest`: the winding number along a vertical ray, exact for closed
  buildings that overlap, touch or nest (a parity test over the whole mesh, such as Open3D's
  ``compute_occupancy``, calls a point inside two overlapping buildings free).
* Batches of points first go through Open3D's distance query: a vehicle whose bounding ball
  around the cable's midpoint clears every surface (and is outside the buildings) is free without
  FCL; only the rest go to FCL. ``fast_path=False`` sends everything to FCL (used by the tests
  to prove both agree).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.space import Space
from urban.scene import Scene
from urban.vehicle import VehicleVolume

EZ = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class AltitudeBand:
    """Allowed quadrotor height above the ground, metres."""

    min_height: float = 10.0
    max_height: float = 120.0

    def __post_init__(self) -> None:
        if not (0 <= self.min_height < self.max_height and np.isfinite(self.max_height)):
            raise InputError(f"altitude band must satisfy 0 <= MIN < MAX, got "
                             f"{self.min_height},{self.max_height}")


def _rotation_z_to(directions: np.ndarray) -> np.ndarray:
    """(m, 3) unit vectors -> (m, 3, 3) rotations taking +z onto each (Rodrigues)."""
    d = directions
    m = len(d)
    v = np.cross(np.broadcast_to(EZ, d.shape), d)
    c = d[:, 2]
    s2 = np.sum(v * v, axis=1)
    vx = np.zeros((m, 3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(s2 > 1e-18, (1 - c) / s2, 0.0)
    rot = np.eye(3)[None] + vx + k[:, None, None] * (vx @ vx)
    flip = (s2 <= 1e-18) & (c < 0)  # pointing straight down: rotate pi about x
    rot[flip] = np.diag([1.0, -1.0, -1.0])
    return rot


PRISM_FACES = np.array([4, 0, 1, 2, 3, 4, 4, 7, 6, 5, 4, 0, 4, 5, 1, 4, 1, 5, 6, 2,
                        4, 2, 6, 7, 3, 4, 3, 7, 4, 0], dtype=np.int64)


class UrbanChecker:
    """Batched validity of quadrotor-with-load configurations and straight moves in a scene."""

    def __reduce__(self):
        """Pickled (for Ray workers, :mod:`cargo_prm.sharding`) as its constructor's arguments:
        the FCL and Open3D objects cannot be pickled, so a copy rebuilds them from the scene."""
        return (type(self), (self.scene, self.vehicle, self.band, self.fast_path))

    def __init__(self, scene: Scene, vehicle: VehicleVolume | None = None,
                 band: AltitudeBand | None = None, fast_path: bool = True) -> None:
        import fcl
        import open3d as o3d

        self.scene = scene
        self.vehicle = vehicle or VehicleVolume()
        self.band = band or AltitudeBand()
        self.fast_path = fast_path
        self._fcl = fcl
        bvh = fcl.BVHModel()
        bvh.beginModel(len(scene.vertices), len(scene.faces))
        bvh.addSubModel(scene.vertices.astype(np.float64), scene.faces.astype(np.int32))
        bvh.endModel()
        self._scene_obj = fcl.CollisionObject(bvh, fcl.Transform())
        self._request = fcl.CollisionRequest()
        self._identity = fcl.Transform()
        self._raycast = o3d.t.geometry.RaycastingScene()
        self._raycast.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                                    o3d.core.Tensor(scene.faces.astype(np.uint32)))
        self._o3c = o3d.core
        from urban import inside

        self._inside = inside.InsideTest(scene.vertices, scene.faces)
        text = f"UrbanChecker|{scene.fingerprint()}|{self.vehicle}|{self.band}|{inside.VERSION}"
        self._fingerprint = hashlib.sha256(text.encode()).hexdigest()[:32]
        self.fcl_calls = 0

    # ------------------------------------------------------------------ space and queries
    def space(self, margin: float = 0.0) -> Space:
        """The planning box: the scene's horizontal planning extent (plus ``margin`` metres)
        times the altitude band above the ground."""
        lo, hi = self.scene.planning_extent
        g = self.scene.ground_z
        return Space(np.array([lo[0] - margin, lo[1] - margin, g + self.band.min_height]),
                     np.array([hi[0] + margin, hi[1] + margin, g + self.band.max_height]))

    def fingerprint(self) -> str:
        return self._fingerprint

    def _tensor(self, points: np.ndarray):
        return self._o3c.Tensor(np.ascontiguousarray(points, dtype=np.float32))

    def surface_distance(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> unsigned distance to the nearest scene triangle, metres (Open3D)."""
        if len(points) == 0:
            return np.empty(0)
        return self._raycast.compute_distance(self._tensor(points)).numpy().astype(float)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> bool, True inside any (closed) building, overlapping, touching or nested
        ones included (:class:`urban.inside.InsideTest`)."""
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        return self._inside(np.asarray(points, dtype=float))

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> signed distance to the nearest obstacle (buildings and the ground),
        metres; negative inside a building or below the ground."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        d = self.surface_distance(pts)
        d = np.where(self.inside(pts), -d, d)
        return np.minimum(d, pts[:, 2] - self.scene.ground_z)

    # ------------------------------------------------------------------ FCL primitives
    def _collides(self, shape, rotation: np.ndarray | None, translation: np.ndarray | None
                  ) -> bool:
        """FCL: does ``shape`` at (rotation, translation) touch the scene? ``None`` for both:
        the identity pose (one shared transform, no per-call construction)."""
        fcl = self._fcl
        tf = self._identity if rotation is None else fcl.Transform(rotation, translation)
        obj = fcl.CollisionObject(shape, tf)
        self.fcl_calls += 1
        return fcl.collide(obj, self._scene_obj, self._request, fcl.CollisionResult()) > 0

    def _capsules_hit(self, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
        """Capsules of ``radius`` from a[i] to b[i] (a sphere where they coincide)."""
        fcl = self._fcl
        axis = b - a
        length = np.linalg.norm(axis, axis=1)
        unit = np.where(length[:, None] > 1e-9, axis / np.maximum(length, 1e-12)[:, None], EZ)
        rot = _rotation_z_to(unit)
        mid = (a + b) / 2
        hit = np.zeros(len(a), dtype=bool)
        for i in range(len(a)):
            shape = fcl.Capsule(radius, float(length[i])) if length[i] > 1e-9 \
                else fcl.Sphere(radius)
            hit[i] = self._collides(shape, rot[i], mid[i])
        return hit

    def _cable_sheets_hit(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The sheet swept by the cable moving from pose a to pose b, as a thin convex prism."""
        fcl = self._fcl
        L, rc = self.vehicle.cable_length, self.vehicle.r_cable
        move = b - a
        normal = np.cross(move, EZ)
        norm = np.linalg.norm(normal, axis=1)
        hit = np.zeros(len(a), dtype=bool)
        idx = np.flatnonzero(norm > 1e-9)  # vertical moves sweep no sheet
        if idx.size == 0:
            return hit
        # every prism's 8 vertices at once: the quad a, b, b - L, a - L offset by -n and +n
        n = (normal[idx] / norm[idx, None] * rc)[:, None, :]
        quad = np.stack([a[idx], b[idx], b[idx] - L * EZ, a[idx] - L * EZ], axis=1)
        verts = np.concatenate([quad - n, quad + n], axis=1)
        for row, i in enumerate(idx):
            hit[i] = self._collides(fcl.Convex(verts[row], 6, PRISM_FACES), None, None)
        return hit

    def _poses_hit_fcl(self, p: np.ndarray) -> np.ndarray:
        """Exact FCL check of the vehicle volume at poses p (surface contact only)."""
        fcl = self._fcl
        v = self.vehicle
        hit = np.zeros(len(p), dtype=bool)
        eye = np.eye(3)
        load = p - v.cable_length * EZ
        mid = p - v.cable_length / 2 * EZ
        for i in range(len(p)):
            hit[i] = (self._collides(fcl.Sphere(v.r_quad), eye, p[i])
                      or self._collides(fcl.Sphere(v.r_load), eye, load[i])
                      or self._collides(fcl.Capsule(v.r_cable, v.cable_length), eye, mid[i]))
        return hit

    # ------------------------------------------------------------------ checker interface
    def _band_ok(self, p: np.ndarray) -> np.ndarray:
        h = p[:, 2] - self.scene.ground_z
        ok = (h >= self.band.min_height - 1e-9) & (h <= self.band.max_height + 1e-9)
        return ok & (h - self.vehicle.below > 0) & np.all(np.isfinite(p), axis=1)

    def points_free(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) quadrotor positions -> bool (n,)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :3]
        return self._band_ok(p) & ~self.hits_scene(p, check=self._band_ok(p))

    def hits_scene(self, points: np.ndarray, check: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) quadrotor positions -> bool (n,): the vehicle touches or is inside a
        building (no altitude band, no ground: what a simulator reports as a crash). Only the
        rows where ``check`` is True are examined (others are False)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :3]
        free = np.ones(len(p), dtype=bool) if check is None else check.copy()
        idx = np.flatnonzero(free)
        if idx.size == 0:
            return np.zeros(len(p), dtype=bool)
        v = self.vehicle
        q = p[idx]
        inside = self.inside(np.concatenate([q, q - v.cable_length * EZ]))
        outside = ~(inside[: len(q)] | inside[len(q):])
        hard = np.ones(len(q), dtype=bool)
        if self.fast_path:
            mid = q - v.cable_length / 2 * EZ
            hard = self.surface_distance(mid) <= v.bounding_radius
        check = np.flatnonzero(outside & hard)
        ok = outside.copy()
        ok[check] = ~self._poses_hit_fcl(q[check])
        hit = np.zeros(len(p), dtype=bool)
        hit[idx] = ~ok
        return hit

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m, 3) starts and ends -> bool (m,): the whole straight move is collision-free."""
        return self._segments_free(a, b, ends_known_free=False)

    def segments_free_from_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:meth:`segments_free` for moves whose ends are known to be free configurations
        (roadmap nodes): the end poses are not checked again, only the sweep between them."""
        return self._segments_free(a, b, ends_known_free=True)

    def _segments_free(self, a: np.ndarray, b: np.ndarray, ends_known_free: bool) -> np.ndarray:
        a = np.atleast_2d(np.asarray(a, dtype=float))[:, :3]
        b = np.atleast_2d(np.asarray(b, dtype=float))[:, :3]
        free = self._band_ok(a) & self._band_ok(b)  # the band is convex: ends suffice
        idx = np.flatnonzero(free)
        if idx.size == 0:
            return free
        if not ends_known_free:
            ends = self.points_free(np.concatenate([a[idx], b[idx]]))
            idx = idx[ends[: idx.size] & ends[idx.size:]]
        free[:] = False
        if idx.size == 0:
            return free
        free[idx] = self._sweeps_ok(a[idx], b[idx])
        return free

    def sweeps_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m, 3) starts and ends -> bool (m,): the whole vehicle moves straight from a to b
        without touching or entering a building, with no altitude band and no ground test
        (take-off and landing columns; ``a`` and ``b`` may be near the ground)."""
        a = np.atleast_2d(np.asarray(a, dtype=float))[:, :3]
        b = np.atleast_2d(np.asarray(b, dtype=float))[:, :3]
        ends = self.hits_scene(np.concatenate([a, b]))
        ok = ~(ends[: len(a)] | ends[len(a):]) & np.all(np.isfinite(a) & np.isfinite(b), axis=1)
        idx = np.flatnonzero(ok)
        if idx.size:
            ok[idx] = self._sweeps_ok(a[idx], b[idx])
        return ok

    def _sweeps_ok(self, sa: np.ndarray, sb: np.ndarray) -> np.ndarray:
        """Moves between poses that are themselves clear: True where the swept volume (quad
        capsule, load capsule, cable sheet) touches nothing."""
        v = self.vehicle
        hard = np.ones(len(sa), dtype=bool)
        if self.fast_path:
            # the move stays inside balls around the ends' cable midpoints that clear everything
            R = v.bounding_radius
            half = v.cable_length / 2 * EZ
            clear = self.surface_distance(np.concatenate([sa - half, sb - half])) - R
            hard = clear[: len(sa)] + clear[len(sa):] <= np.linalg.norm(sb - sa, axis=1)
        ok = ~hard
        h = np.flatnonzero(hard)
        if h.size:
            L = v.cable_length * EZ
            hit = self._capsules_hit(sa[h], sb[h], v.r_quad)
            rest = h[~hit]
            hit_load = self._capsules_hit(sa[rest] - L, sb[rest] - L, v.r_load)
            rest = rest[~hit_load]
            hit_sheet = self._cable_sheets_hit(sa[rest], sb[rest])
            ok[rest[~hit_sheet]] = True
        return ok

    def roof_below(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> (n,) scene z of the first building surface straight below each point
        (Open3D ray cast), or NaN where only the ground lies below."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :3]
        rays = np.concatenate([p, np.broadcast_to(-EZ, p.shape)], axis=1)
        t = self._raycast.cast_rays(self._tensor(rays))["t_hit"].numpy().astype(float)
        z = p[:, 2] - t
        return np.where(np.isfinite(t) & (z > self.scene.ground_z + 1e-6), z, np.nan)
