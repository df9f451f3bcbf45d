"""Counter-based noise: each robot's random numbers depend on its key and the step, not on the
batch it shares.

PRM-RL's edge verdicts must not change when an edge is validated alone or among thousands, so
a rollout's noise cannot come from one generator shared by the batch (a robot's draws would then
depend on its position in the batch). Here every draw is a pure function of ``(key, counter,
channel)``: a SplitMix64 hash (Steele, Lea and Flood, 2014) mapped to a uniform in (0, 1), then to
a standard normal by the Box-Muller transform. Vectorised over the batch; no state.

The per-step draws (:func:`keyed_uniform`, :func:`keyed_normal`) run as one compiled (numba)
loop: the numpy form costs about thirty array operations per draw, which dominated a rollout
step's fixed cost at small batches. :func:`keyed_uniform_numpy` is the numpy reference (the
same bits, tested).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser of uint64 values (elementwise, wraps modulo 2**64)."""
    with np.errstate(over="ignore"):
        z = (np.asarray(x, dtype=np.uint64) + _GOLDEN).astype(np.uint64)
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))


def _mix(keys: np.ndarray, counter: int, channel: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        h = splitmix64(keys[:, None] ^ splitmix64(np.uint64(counter) * _GOLDEN))
        return splitmix64(h ^ (channel[None, :].astype(np.uint64) * _M2))


def keyed_uniform_numpy(keys: np.ndarray, counter: int, k: int) -> np.ndarray:
    """Numpy reference of :func:`keyed_uniform` (bit for bit the same values)."""
    bits = _mix(np.asarray(keys, dtype=np.uint64), int(counter), np.arange(k))
    return ((bits >> np.uint64(11)).astype(np.float64) + 0.5) / float(1 << 53)


@njit(cache=True, nogil=True)
def _splitmix(z):
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def _uniform_kernel(keys, counter, k):
    out = np.empty((keys.size, k))
    c = _splitmix(counter * np.uint64(0x9E3779B97F4A7C15))
    for i in range(keys.size):
        h = _splitmix(keys[i] ^ c)
        for j in range(k):
            bits = _splitmix(h ^ (np.uint64(j) * np.uint64(0x94D049BB133111EB)))
            out[i, j] = (float(bits >> np.uint64(11)) + 0.5) / 9007199254740992.0
    return out


@njit(cache=True, nogil=True)
def _normal_kernel(keys, counter, k):
    u = _uniform_kernel(keys, counter, 2 * k)
    out = np.empty((keys.size, k))
    for i in range(keys.size):
        for j in range(k):
            out[i, j] = math.sqrt(-2.0 * math.log(u[i, j])) * math.cos(2.0 * math.pi
                                                                       * u[i, k + j])
    return out


def keyed_uniform(keys: np.ndarray, counter: int, k: int) -> np.ndarray:
    """(B,) uint64 keys -> (B, k) uniforms in the open interval (0, 1) for this counter."""
    return _uniform_kernel(np.ascontiguousarray(keys, dtype=np.uint64),
                           np.uint64(int(counter) & 0xFFFFFFFFFFFFFFFF), int(k))


def keyed_normal(keys: np.ndarray, counter: int, k: int) -> np.ndarray:
    """(B,) uint64 keys -> (B, k) standard normals for this counter (Box-Muller)."""
    return _normal_kernel(np.ascontiguousarray(keys, dtype=np.uint64),
                          np.uint64(int(counter) & 0xFFFFFFFFFFFFFFFF), int(k))


def edge_keys(seed: int, a: np.ndarray, b: np.ndarray, n_rollouts: int) -> np.ndarray:
    """Keys of ``n_rollouts`` rollouts of each edge a[i] -> b[i]: (m * n_rollouts,) uint64, in
    edge-major order. A key depends only on the seed, the edge's end points (their float64
    bytes) and the rollout's number, never on which other edges share the batch."""
    a = np.ascontiguousarray(np.atleast_2d(a), dtype=np.float64)
    b = np.ascontiguousarray(np.atleast_2d(b), dtype=np.float64)
    bits = np.concatenate([a, b], axis=1).view(np.uint64)  # (m, 2d) exact float64 bit patterns
    with np.errstate(over="ignore"):
        h = np.full(len(a), splitmix64(np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF)))
        for j in range(bits.shape[1]):  # a few columns: vectorised over all edges
            h = splitmix64(h ^ bits[:, j])
        return splitmix64(np.repeat(h, n_rollouts)
                          ^ np.tile(np.arange(n_rollouts, dtype=np.uint64) * _M1, len(a)))
