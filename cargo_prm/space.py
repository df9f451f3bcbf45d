"""Configuration space: an axis-aligned box with seeded uniform sampling and a Euclidean metric."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cargo_prm.errors import InputError


@dataclass(frozen=True)
class Space:
    """An axis-aligned box ``low <= x <= high`` in ``d`` dimensions.

    Units are those of the robot's frame (metres for the indoor map frame and the urban ENU frame).

    Attributes:
        low: (d,) lower corner.
        high: (d,) upper corner.
        weights: (d,) per-axis weights of the metric ``sqrt(sum(w * (a - b)**2))``; ones by
            default.
    """

    low: np.ndarray
    high: np.ndarray
    weights: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=float).reshape(-1)
        high = np.asarray(self.high, dtype=float).reshape(-1)
        if low.shape != high.shape or low.size == 0:
            raise InputError(f"space bounds must be two equal-length vectors, got {low} and {high}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise InputError(f"space bounds must be finite with high > low, got {low} and {high}")
        weights = (
            np.ones_like(low)
            if self.weights is None
            else np.asarray(self.weights, dtype=float).reshape(-1)
        )
        if weights.shape != low.shape or np.any(weights <= 0):
            raise InputError("space weights must be positive, one per axis")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "weights", weights)

    @property
    def dim(self) -> int:
        """Number of dimensions ``d``."""
        return int(self.low.size)

    @property
    def extent(self) -> float:
        """Length of the box's diagonal under the metric."""
        return float(self.distance(self.low[None], self.high[None])[0])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` points uniformly in the box; returns (n, d)."""
        return rng.uniform(self.low, self.high, size=(int(n), self.dim))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each of (n, d) points lies in the closed box; returns bool (n,)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return np.all((pts >= self.low) & (pts <= self.high), axis=1)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weighted Euclidean distance between rows of ``a`` and ``b`` (broadcast); returns (n,)."""
        diff = np.atleast_2d(np.asarray(a, dtype=float)) - np.atleast_2d(np.asarray(b, dtype=float))
        return np.sqrt(np.sum(self.weights * diff * diff, axis=-1))

    def scaled(self, points: np.ndarray) -> np.ndarray:
        """Points mapped so that plain Euclidean distance equals :meth:`distance` (for KD-trees)."""
        return np.asarray(points, dtype=float) * np.sqrt(self.weights)

    def to_dict(self) -> dict:
        """Plain-JSON description (for roadmap headers)."""
        return {
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "weights": self.weights.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Space:
        """Inverse of :meth:`to_dict`."""
        return cls(np.asarray(data["low"]), np.asarray(data["high"]), np.asarray(data["weights"]))
