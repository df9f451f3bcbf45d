"""The collision-checker seam: batched validity of configurations and straight segments."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class CollisionChecker(Protocol):
    """Decides which configurations and straight segments are free.

    Both calls are batched: one call answers for many points or segments, so implementations can
    vectorise (grid look-ups, FCL batches, ray casts) instead of looping in Python.
    """

    def points_free(self, points: np.ndarray) -> np.ndarray:
        """(n, d) configurations -> bool (n,), True where the robot there is collision-free."""
        ...

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m, d) starts and (m, d) ends -> bool (m,), True where the whole segment is free.

        Exact: a segment that touches an obstacle anywhere, however briefly, is not free.
        """
        ...

    def fingerprint(self) -> str:
        """A stable digest of the map and checker settings; roadmaps record it to detect reuse
        on another map."""
        ...
