"""Scene checks of flown states: the whole vehicle as it really is, and the motion in between.

PRM-RL's rollouts (:mod:`urban.prm_rl`) and the executive's simulated flights are checked here
at every control step (0.05 s) for the quadrotor, the cable and the load **at its swung
position** (``q`` from the simulated state, not straight down), against the scene's buildings
and the altitude band.

What one control step covers. The simulator records the state at each of its physics steps
(``SwingFreeSim.record_substeps``: 10 steps of 5 ms per control step). A *track* is a point of
the vehicle followed over those 11 samples: the quadrotor's centre (ball of ``r_quad``), the
load (``r_load``) and, where the two end balls do not already cover the cable's tube (radius
``r_cable``), points of the cable at fractions ``u`` of its length (balls of a radius
``sqrt(r_cable^2 + (h/2)^2)`` at spacing ``h`` along the cable, which covers the tube between
them). Each track is checked with ONE FCL capsule from its first to its last sample whose
radius is the ball's plus ``d``, the largest distance of any sample of the track from that
chord, plus ``SUBSTEP_SLACK``. Why this covers the motion between samples: between two physics
samples h_p = 5 ms apart a point moving with acceleration at most A deviates from the straight
line between them by at most A h_p^2 / 8 (the interpolation error of a C^2 curve);
``SUBSTEP_SLACK`` = 1 mm allows A = 320 m/s^2, far over what the flight produces (the
commanded acceleration is bounded by 6 m/s^2, and a test measures the largest acceleration of
quadrotor and load in noisy rollouts by finite differences). Every point of a track therefore
lies within ``d + SUBSTEP_SLACK`` of its chord at all times, so the capsule holds the whole
ball swept by the track over the control step. The safety margin already inside the radii
(``VehicleVolume.safety_margin``) is not spent on the sampling.

Inside buildings. FCL sees surfaces only. A flight is checked from a free start (the start pose
itself gets the same check with a one-sample track, plus the winding-number inside test of the
quadrotor's and the load's centres); a vehicle whose swept volume touches no surface in any
step cannot have entered a closed building, so no inside test is needed after the start.

Fast path. Around the cable's midpoint at the step's first sample, a ball of radius ``rho``
(the farthest any track sample gets from it, plus the track's radius and slack) holds the
whole swept vehicle; where Open3D's distance to the nearest triangle exceeds ``rho`` the step
is free without FCL (that ball is connected, surface-free and holds the vehicle's previous,
outside pose, so it lies outside every building). One Open3D query per step for the batch.

Distance memo. Over a flight the nearest surface is usually metres away while the vehicle moves
centimetres per step, so the distance need not be asked every step. The distance to the scene
is 1-Lipschitz: a robot that was ``d_ref`` from the nearest surface at a point ``c_ref`` is at
least ``d_ref - |c - c_ref|`` from it at any ``c``. A :class:`DistanceMemo` keeps, per robot,
the last point Open3D was asked at and its answer; a step whose ball (centre ``c``, radius
``rho``) satisfies ``|c - c_ref| + rho + FLOAT_SLACK < d_ref`` is free without asking again
(the same argument as the fast path, with that lower bound for the distance; ``FLOAT_SLACK``
covers Open3D's float32 arithmetic). Every other step asks, and its answer becomes the memo.
The verdicts are those of asking every step.

The geometry of a step (tracks, chord deviations, ``rho``) and the band test are compiled
(numba), one pass over the batch's samples.

Altitude band. The quadrotor's height above the ground must stay in the band and the load must
stay above the ground at every physics sample (the band is checked on the samples, as the
simulator checks its own band; between samples the deviation is the slack above).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

from urban.collision import UrbanChecker, _rotation_z_to

SUBSTEP_SLACK = 1e-3  # m: the deviation between 5 ms samples at accelerations up to 320 m/s^2
FLOAT_SLACK = 1e-3  # m: Open3D's float32 distances and points, 1 km from the origin (< 1e-4 m)


def cable_fractions(r_quad: float, r_load: float, r_cable: float,
                    length: float) -> tuple[np.ndarray, float]:
    """Fractions ``u`` (0 quadrotor, 1 load) of the cable's interior tracks and their ball
    radius, so that the end balls and these balls together hold the cable's tube of
    ``r_cable`` (metres). Empty when the end balls already hold it (the default vehicle)."""
    # a tube point at axial distance s from a ball centre of radius R is inside if
    # s^2 + r_cable^2 <= R^2: the end balls cover [0, s_q] and [L - s_l, L]
    s_q = np.sqrt(max(r_quad ** 2 - r_cable ** 2, 0.0))
    s_l = np.sqrt(max(r_load ** 2 - r_cable ** 2, 0.0))
    lo, hi = min(s_q, length), max(length - s_l, 0.0)
    if lo >= hi:
        return np.empty(0), 0.0
    gap = hi - lo
    n = max(1, int(np.ceil(gap / (2 * r_cable))))  # spacing h <= 2 r_cable
    h = gap / n
    centres = lo + h * (np.arange(n) + 0.5)
    return centres / length, float(np.sqrt(r_cable ** 2 + (h / 2) ** 2))


def _step_geometry(states, cable, fractions, radii, ground, lo, hi, r_load, slack, a_out,
                   b_out, rad_out, centre_out, reach_out, band_out):  # pragma: no cover
    """Per robot of (S, B, 15) samples: each track's chord ends (B, K, 3) and capsule radius
    (B, K) (ball + deviation from the chord + ``slack``), the cable midpoint at the first
    sample (B, 3), the reach ``rho`` (B,), and the band test (B,) (module docstring)."""
    S, B = states.shape[0], states.shape[1]
    K = radii.shape[0]
    for i in range(B):
        L = cable[i]
        ok = True
        for s in range(S):
            h = states[s, i, 2] - ground
            load_h = h + L * states[s, i, 8] - r_load
            if not (h >= lo and h <= hi and load_h > 0.0):  # NaN fails too
                ok = False
        band_out[i] = ok
        qx0, qy0, qz0 = states[0, i, 0], states[0, i, 1], states[0, i, 2]
        cx = qx0 + 0.5 * L * states[0, i, 6]
        cy = qy0 + 0.5 * L * states[0, i, 7]
        cz = qz0 + 0.5 * L * states[0, i, 8]
        centre_out[i, 0], centre_out[i, 1], centre_out[i, 2] = cx, cy, cz
        reach = 0.0
        for k in range(K):
            u = 0.0 if k == 0 else (1.0 if k == K - 1 else fractions[k - 1])
            # chord: the track's first and last sample
            ax = states[0, i, 0] + u * L * states[0, i, 6]
            ay = states[0, i, 1] + u * L * states[0, i, 7]
            az = states[0, i, 2] + u * L * states[0, i, 8]
            bx = states[S - 1, i, 0] + u * L * states[S - 1, i, 6]
            by = states[S - 1, i, 1] + u * L * states[S - 1, i, 7]
            bz = states[S - 1, i, 2] + u * L * states[S - 1, i, 8]
            ex, ey, ez = bx - ax, by - ay, bz - az
            den = max(ex * ex + ey * ey + ez * ez, 1e-18)
            dev = 0.0
            far = 0.0
            for s in range(S):
                px = states[s, i, 0] + u * L * states[s, i, 6]
                py = states[s, i, 1] + u * L * states[s, i, 7]
                pz = states[s, i, 2] + u * L * states[s, i, 8]
                rx, ry, rz = px - ax, py - ay, pz - az
                t = min(max((rx * ex + ry * ey + rz * ez) / den, 0.0), 1.0)
                dx, dy, dz = rx - t * ex, ry - t * ey, rz - t * ez
                dev = max(dev, math.sqrt(dx * dx + dy * dy + dz * dz))
                fx, fy, fz = px - cx, py - cy, pz - cz
                far = max(far, math.sqrt(fx * fx + fy * fy + fz * fz))
            r = radii[k] + dev + slack
            rad_out[i, k] = r
            a_out[i, k, 0], a_out[i, k, 1], a_out[i, k, 2] = ax, ay, az
            b_out[i, k, 0], b_out[i, k, 1], b_out[i, k, 2] = bx, by, bz
            reach = max(reach, far + r)
        reach_out[i] = reach


if njit is not None:
    _step_geometry = njit(cache=True)(_step_geometry)


@dataclass
class DistanceMemo:
    """Per robot: the point Open3D was last asked at (B, 3; NaN: never) and its distance to the
    nearest surface there (B,), metres (module docstring). Follows the batch with
    :meth:`select`; :meth:`reset` forgets everything (a new set of flights)."""

    centre: np.ndarray
    distance: np.ndarray

    @classmethod
    def empty(cls, batch: int) -> DistanceMemo:
        return cls(np.full((batch, 3), np.nan), np.full(batch, -np.inf))

    def select(self, keep: np.ndarray) -> None:
        self.centre, self.distance = self.centre[keep], self.distance[keep]


@dataclass
class CheckCounts:
    """Work done: states checked, those whose distance was asked (not certified by the
    memo), those that needed FCL, FCL collide calls, seconds spent."""

    states: int = 0
    distance_queries: int = 0
    fcl_states: int = 0
    fcl_calls: int = 0
    seconds: float = 0.0


class SweptVehicleCheck:
    """Batched scene checks of flown quadrotor-load states (module docstring).

    ``checker`` gives the scene, its BVH and distance query, the vehicle's radii and the band.
    The cable's length in the check is the flown one (per robot where the load varies).
    """

    def __init__(self, checker: UrbanChecker) -> None:
        self.checker = checker
        v = checker.vehicle
        self.fractions, self.r_mid = cable_fractions(v.r_quad, v.r_load, v.r_cable,
                                                     v.cable_length)
        self.counts = CheckCounts()

    def band_ok(self, states: np.ndarray, cable: np.ndarray) -> np.ndarray:
        """(S, B, 15) samples -> (B,): every sample's quadrotor height inside the band and its
        load above the ground (with the load's radius)."""
        g = self.checker.scene.ground_z
        band = self.checker.band
        h = states[:, :, 2] - g
        load_h = h + cable[None, :] * states[:, :, 8] - self.checker.vehicle.r_load
        return np.all((h >= band.min_height) & (h <= band.max_height) & (load_h > 0.0)
                      & np.isfinite(h), axis=0)

    def start_free(self, states: np.ndarray, cable: np.ndarray) -> np.ndarray:
        """(B, 15) start states -> (B,): the swung pose is in the band, touches no surface,
        and neither the quadrotor's nor the load's centre is inside a building."""
        s = states[None]
        ok = self.band_ok(s, cable)
        idx = np.flatnonzero(ok)
        if idx.size:
            quad = states[idx, 0:3]
            load = quad + cable[idx, None] * states[idx, 6:9]
            inside = self.checker.inside(np.concatenate([quad, load]))
            ok[idx] = ~(inside[:idx.size] | inside[idx.size:])
        idx = np.flatnonzero(ok)
        if idx.size:
            ok[idx] = ~self.hits(s[:, idx], cable[idx])
        return ok

    def step_free(self, states: np.ndarray, cable: np.ndarray,
                  memo: DistanceMemo | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(S, B, 15) samples of one control step (first: the state it started from) and (B,)
        flown cable lengths -> ``(free, in_band)``, bool (B,) each: the swept vehicle touches
        no building surface; every sample lies in the altitude band. ``memo``: the batch's
        :class:`DistanceMemo` (updated here), which spares distance queries."""
        t0 = time.perf_counter()
        try:
            hit, in_band = self._check(states, cable, memo)
            return ~hit, in_band
        finally:
            self.counts.seconds += time.perf_counter() - t0

    def step_clear(self, states: np.ndarray, cable: np.ndarray, margin: np.ndarray,
                   memo: DistanceMemo | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step_free` with a clearance margin: ``(free, clear, in_band)``, bool (B,)
        each; ``clear``: the swept vehicle also keeps ``margin`` (B,) metres from every surface
        (each track's capsule grown by it; ``clear`` implies ``free``). One check with the grown
        capsules (the memo's distances hold for any radius); only the robots it flags are
        checked again with the vehicle's own."""
        t0 = time.perf_counter()
        try:
            margin = np.broadcast_to(np.asarray(margin, dtype=float), (states.shape[1],))
            hit, in_band = self._check(states, cable, memo, margin)
            clear = ~hit
            free = clear.copy()
            again = np.flatnonzero(hit & (margin > 0))
            if again.size:
                cable = np.broadcast_to(np.asarray(cable, dtype=float), (states.shape[1],))
                free[again] = ~self._check(states[:, again], cable[again], None)[0]
            return free, clear, in_band
        finally:
            self.counts.seconds += time.perf_counter() - t0

    def hits(self, states: np.ndarray, cable: np.ndarray,
             extra: np.ndarray | None = None) -> np.ndarray:
        """(S, B, 15) samples -> (B,): a track's capsule touches the scene (module docstring);
        ``extra`` (B,) metres grows every capsule of a robot (a clearance margin)."""
        t0 = time.perf_counter()
        try:
            return self._check(states, cable, None, extra)[0]
        finally:
            self.counts.seconds += time.perf_counter() - t0

    def _geometry(self, states: np.ndarray, cable: np.ndarray):
        S, B = states.shape[:2]
        K = len(self.fractions) + 2
        v = self.checker.vehicle
        radii = np.r_[v.r_quad, np.full(len(self.fractions), self.r_mid), v.r_load]
        a, b = np.empty((B, K, 3)), np.empty((B, K, 3))
        rad, centre, reach = np.empty((B, K)), np.empty((B, 3)), np.empty(B)
        band = np.empty(B, dtype=bool)
        _step_geometry(np.ascontiguousarray(states, dtype=float),
                       np.ascontiguousarray(np.broadcast_to(cable, (B,)), dtype=float),
                       np.ascontiguousarray(self.fractions, dtype=float), radii,
                       float(self.checker.scene.ground_z), float(self.checker.band.min_height),
                       float(self.checker.band.max_height), float(v.r_load), SUBSTEP_SLACK,
                       a, b, rad, centre, reach, band)
        return a, b, rad, centre, reach, band

    def _check(self, states: np.ndarray, cable: np.ndarray, memo: DistanceMemo | None,
               extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        S, B = states.shape[:2]
        self.counts.states += B
        if B == 0:
            return np.zeros(0, dtype=bool), np.ones(0, dtype=bool)
        a, b, rad, centre, reach, in_band = self._geometry(states, np.asarray(cable, float))
        if extra is not None:  # every capsule grown by the robot's margin, and so its reach
            grow = np.broadcast_to(np.asarray(extra, dtype=float), (B,))
            rad, reach = rad + grow[:, None], reach + grow
        ask = np.ones(B, dtype=bool)
        if memo is not None:  # certified free by the last answer (1-Lipschitz distance)
            moved = np.linalg.norm(centre - memo.centre, axis=1)
            ask = ~(moved + reach + FLOAT_SLACK < memo.distance)  # NaN (never asked): ask
        idx = np.flatnonzero(ask)
        self.counts.distance_queries += idx.size
        dist = self.checker.surface_distance(centre[idx])
        if memo is not None:
            memo.centre[idx], memo.distance[idx] = centre[idx], dist
        hard = idx[dist <= reach[idx]]
        hit = np.zeros(B, dtype=bool)
        self.counts.fcl_states += hard.size
        if hard.size:
            hit[hard] = self._capsules_hit(a[hard], b[hard], rad[hard])
        return hit, in_band

    def _capsules_hit(self, a: np.ndarray, b: np.ndarray, rad: np.ndarray) -> np.ndarray:
        """(m, K, 3) chord ends and (m, K) radii -> (m,): any of a robot's K capsules touches
        the scene (one FCL collide per capsule, stopping at the first hit)."""
        fcl = self.checker._fcl
        axis = b - a
        length = np.linalg.norm(axis, axis=-1)
        unit = np.where(length[..., None] > 1e-9, axis / np.maximum(length, 1e-12)[..., None],
                        np.array([0.0, 0.0, 1.0]))
        m, K = length.shape
        rot = _rotation_z_to(unit.reshape(-1, 3)).reshape(m, K, 3, 3)
        mid = 0.5 * (a + b)
        hit = np.zeros(m, dtype=bool)
        for i in range(m):
            for k in range(K):
                shape = (fcl.Capsule(float(rad[i, k]), float(length[i, k]))
                         if length[i, k] > 1e-9 else fcl.Sphere(float(rad[i, k])))
                self.counts.fcl_calls += 1
                if self.checker._collides(shape, rot[i, k], mid[i, k]):
                    hit[i] = True
                    break
        return hit
