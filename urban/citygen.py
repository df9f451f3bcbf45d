"""Seeded city-block meshes: a street grid, blocks of buildings with varied footprints
(rectangles and L-shapes) and heights, and a few towers. Buildings are closed prisms that never
overlap, so the city is watertight and inside tests work. Frame: ENU metres, z up, ground z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RECT_CAPS = np.array([[0, 1, 2], [0, 2, 3]])
L_CAPS = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [3, 4, 5]])


@dataclass(frozen=True)
class CitySpec:
    """Layout of a generated city (metres)."""

    size: float = 1600.0  # side of the square city
    block: float = 100.0  # side of a block between streets
    street: float = 22.0  # street width
    setback: tuple[float, float] = (2.0, 6.0)
    lots: tuple[int, int] = (1, 3)  # lots per block side
    height_median: float = 22.0
    height_range: tuple[float, float] = (6.0, 90.0)
    towers: int = 8
    tower_height: tuple[float, float] = (130.0, 220.0)
    plaza_fraction: float = 0.06  # blocks left empty


def prism(footprint: np.ndarray, caps: np.ndarray, z0: float, z1: float):
    """Closed prism over a counter-clockwise footprint (k, 2) with cap triangles."""
    k = len(footprint)
    bottom = np.column_stack([footprint, np.full(k, z0)])
    top = np.column_stack([footprint, np.full(k, z1)])
    vertices = np.concatenate([bottom, top])
    i = np.arange(k)
    j = (i + 1) % k
    sides = np.concatenate([np.stack([i, j, j + k], 1), np.stack([i, j + k, i + k], 1)])
    faces = np.concatenate([caps[:, ::-1], caps + k, sides])
    return vertices, faces


def _footprint(rng: np.random.Generator, x0: float, y0: float, x1: float, y1: float):
    w, h = x1 - x0, y1 - y0
    if rng.random() < 0.3 and w > 14 and h > 14:  # L-shape
        w2 = float(rng.uniform(0.35, 0.7)) * w
        h1 = float(rng.uniform(0.35, 0.7)) * h
        pts = np.array([[0, 0], [w, 0], [w, h1], [w2, h1], [w2, h], [0, h]])
        if rng.random() < 0.5:  # turn by 180 degrees: still counter-clockwise
            pts = np.column_stack([w - pts[:, 0], h - pts[:, 1]])
        return pts + [x0, y0], L_CAPS
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), RECT_CAPS


def make_city(seed: int, spec: CitySpec = CitySpec()) -> tuple[np.ndarray, np.ndarray, dict]:
    """Vertices (n, 3), faces (m, 3) and a summary of a seeded city centred on (0, 0)."""
    rng = np.random.default_rng(seed)
    pitch = spec.block + spec.street
    n_blocks = int(spec.size // pitch)
    start = -n_blocks * pitch / 2 + spec.street / 2
    verts, faces, heights = [], [], []
    offset = 0
    tower_blocks = set(rng.choice(n_blocks * n_blocks, size=spec.towers, replace=False).tolist())
    for bi in range(n_blocks):
        for bj in range(n_blocks):
            block_id = bi * n_blocks + bj
            if block_id not in tower_blocks and rng.random() < spec.plaza_fraction:
                continue
            bx, by = start + bi * pitch, start + bj * pitch
            if block_id in tower_blocks:
                lots = [(bx, by, bx + spec.block, by + spec.block)]
            else:
                nx, ny = (int(v) for v in rng.integers(spec.lots[0], spec.lots[1] + 1, size=2))
                xs = np.sort(np.r_[0, rng.uniform(0.25, 0.75, nx - 1), 1]) * spec.block
                ys = np.sort(np.r_[0, rng.uniform(0.25, 0.75, ny - 1), 1]) * spec.block
                lots = [(bx + xs[i], by + ys[j], bx + xs[i + 1], by + ys[j + 1])
                        for i in range(nx) for j in range(ny)]
            for x0, y0, x1, y1 in lots:
                s = rng.uniform(*spec.setback, size=4)
                fx0, fy0, fx1, fy1 = x0 + s[0], y0 + s[1], x1 - s[2], y1 - s[3]
                if fx1 - fx0 < 6 or fy1 - fy0 < 6:
                    continue
                if block_id in tower_blocks:
                    height = float(rng.uniform(*spec.tower_height))
                    cx, cy = (fx0 + fx1) / 2, (fy0 + fy1) / 2
                    half = float(rng.uniform(12, 22))
                    fx0, fx1, fy0, fy1 = cx - half, cx + half, cy - half, cy + half
                else:
                    height = float(np.clip(rng.lognormal(np.log(spec.height_median), 0.5),
                                           *spec.height_range))
                pts, caps = _footprint(rng, fx0, fy0, fx1, fy1)
                v, f = prism(pts, caps, 0.0, height)
                verts.append(v)
                faces.append(f + offset)
                offset += len(v)
                heights.append(height)
    summary = {"buildings": len(heights), "blocks": n_blocks * n_blocks,
               "max_height": float(max(heights)), "median_height": float(np.median(heights)),
               "street_pitch": pitch, "n_blocks": n_blocks}
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64), summary


def street_point(summary: dict, i: int, j: int) -> tuple[float, float]:
    """Centre (metres) of street intersection (i, j), 0 <= i, j <= ``n_blocks``."""
    n, p = summary["n_blocks"], summary["street_pitch"]
    return (-n * p / 2 + i * p, -n * p / 2 + j * p)
