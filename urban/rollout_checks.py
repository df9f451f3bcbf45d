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

Altitude band. The quadrotor's height above the ground must stay in the band and the load must
stay above the ground at every physics sample (the band is checked on the samples, as the
simulator checks its own band; between samples the deviation is the slack above).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from urban.collision import UrbanChecker, _rotation_z_to

SUBSTEP_SLACK = 1e-3  # m: the deviation between 5 ms samples at accelerations up to 320 m/s^2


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


@dataclass
class CheckCounts:
    """Work done: states checked, those that needed FCL, FCL collide calls, seconds spent."""

    states: int = 0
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

    def _tracks(self, states: np.ndarray, cable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, B, 15) states, (B,) cable lengths -> (S, B, K, 3) track points and (K,) radii."""
        v = self.checker.vehicle
        quad = states[:, :, 0:3]
        load = quad + cable[None, :, None] * states[:, :, 6:9]
        u = np.r_[0.0, self.fractions, 1.0]
        pts = quad[:, :, None, :] + u[None, None, :, None] * (load - quad)[:, :, None, :]
        radii = np.r_[v.r_quad, np.full(len(self.fractions), self.r_mid), v.r_load]
        return pts, radii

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

    def step_free(self, states: np.ndarray, cable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, B, 15) samples of one control step (first: the state it started from) and (B,)
        flown cable lengths -> ``(free, in_band)``, bool (B,) each: the swept vehicle touches
        no building surface; every sample lies in the altitude band."""
        in_band = self.band_ok(states, cable)
        return ~self.hits(states, cable), in_band

    def step_clear(self, states: np.ndarray, cable: np.ndarray, margin: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(S, B, 15) samples of one control step, (B,) cable lengths and (B,) clearance
        margins (m, 0 for none) -> ``(free, clear)``, bool (B,) each: the swept vehicle touches
        no building surface; it also keeps ``margin`` metres from every surface (each track's
        ball grown by the margin; ``clear`` implies ``free``). One check with the grown balls;
        only the robots it flags are checked again with the vehicle's own."""
        margin = np.broadcast_to(np.asarray(margin, dtype=float), (states.shape[1],))
        clear = ~self.hits(states, cable, margin)
        free = clear.copy()
        again = np.flatnonzero(~clear & (margin > 0))
        if again.size:
            free[again] = ~self.hits(states[:, again], np.asarray(cable, dtype=float)[again])
        return free, clear

    def hits(self, states: np.ndarray, cable: np.ndarray,
             extra: np.ndarray | None = None) -> np.ndarray:
        """(S, B, 15) samples -> (B,): a track's capsule touches the scene (module docstring);
        ``extra`` (B,) metres grows every ball of a robot (a clearance margin)."""
        t0 = time.perf_counter()
        try:
            return self._hits(states, cable, extra)
        finally:
            self.counts.seconds += time.perf_counter() - t0

    def _hits(self, states: np.ndarray, cable: np.ndarray,
              extra: np.ndarray | None = None) -> np.ndarray:
        S, B = states.shape[:2]
        self.counts.states += B
        if B == 0:
            return np.zeros(0, dtype=bool)
        pts, radii = self._tracks(states, np.asarray(cable, dtype=float))  # (S, B, K, 3)
        if extra is not None:
            radii = radii[None, :] + np.asarray(extra, dtype=float).reshape(B, 1)  # (B, K)
        a, b = pts[0], pts[-1]  # chords (B, K, 3)
        if S > 2:
            ab = b - a
            den = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
            rel = pts - a[None]
            t = np.clip(np.sum(rel * ab[None], axis=-1) / den[None], 0.0, 1.0)
            dev = np.linalg.norm(rel - t[..., None] * ab[None], axis=-1).max(axis=0)  # (B, K)
        else:
            dev = np.zeros(a.shape[:2])
        rad = np.atleast_2d(radii) + dev + SUBSTEP_SLACK  # (B, K)
        centre = 0.5 * (pts[0, :, 0] + pts[0, :, -1])  # cable midpoint at the first sample
        reach = (np.linalg.norm(pts - centre[None, :, None, :], axis=-1).max(axis=0)
                 + rad).max(axis=1)  # (B,)
        hard = self.checker.surface_distance(centre) <= reach
        hit = np.zeros(B, dtype=bool)
        idx = np.flatnonzero(hard)
        self.counts.fcl_states += idx.size
        if idx.size:
            hit[idx] = self._capsules_hit(a[idx], b[idx], rad[idx])
        return hit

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
