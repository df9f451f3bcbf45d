"""Shared fixtures: small robot-agnostic worlds for testing the roadmap core."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from cargo_prm import EdgeBatch, Space, StraightLine


class DiscWorld:
    """A 2-D box with circular obstacles; exact point and segment tests (not the grid code)."""

    def __init__(self, centres, radii):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        self.radii = np.asarray(radii, dtype=float).reshape(-1)

    def points_free(self, points):
        pts = np.atleast_2d(points)[:, :2]
        d = np.linalg.norm(pts[:, None, :] - self.centres[None], axis=2)
        return np.all(d > self.radii[None], axis=1)

    def segments_free(self, a, b):
        a = np.atleast_2d(a)[:, :2]
        b = np.atleast_2d(b)[:, :2]
        ab = b - a
        denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)[:, None]
        t = np.clip(np.einsum("mk,mck->mc", ab, self.centres[None] - a[:, None]) / denom, 0, 1)
        closest = a[:, None] + t[..., None] * ab[:, None]
        d = np.linalg.norm(closest - self.centres[None], axis=2)
        return np.all(d > self.radii[None], axis=1)

    def fingerprint(self):
        return hashlib.sha256(self.centres.tobytes() + self.radii.tobytes()).hexdigest()[:32]


class OneWayPlanner:
    """An asymmetric planner: may only move towards +x (like a policy that cannot reverse)."""

    symmetric = False

    def __init__(self, space, checker):
        self.space = space
        self.checker = checker

    def connect(self, a, b):
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        ok = (b[:, 0] >= a[:, 0]) & self.checker.segments_free(a, b)
        cost = self.space.distance(a, b)
        return EdgeBatch(ok, cost, ok.astype(float))

    def fingerprint(self):
        return "one-way|" + self.checker.fingerprint()


@pytest.fixture
def disc_world():
    space = Space(np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0], [2.0, 8.0]], [2.0, 1.0])
    return space, checker, StraightLine(space, checker)
