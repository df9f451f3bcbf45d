"""Memory a job may use, and a refusal before allocating more than that.

The limit is the memory the system reports available now (``MemAvailable`` in
``/proc/meminfo``), or the cgroup's remaining allowance when that is smaller (containers).
Where neither can be read (not Linux) there is no limit.
"""

from __future__ import annotations

import math
from pathlib import Path

from cargo_prm.errors import InputError


def format_bytes(n: float) -> str:
    """``n`` bytes as ``1.5 TiB`` / ``12.5 GiB`` / ``300 MiB``."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def available_bytes() -> float:
    """Bytes this process can still allocate without swapping or the OOM killer (inf: unknown)."""
    limit = math.inf
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                limit = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        pass
    cap, used = _read_int("/sys/fs/cgroup/memory.max"), _read_int("/sys/fs/cgroup/memory.current")
    if cap is not None and used is not None:
        limit = min(limit, max(cap - used, 0))
    return float(limit)


def check_fits(needed: float, what: str, hint: str, limit: float | None = None) -> None:
    """Raise :class:`InputError` when ``needed`` bytes exceed ``limit`` (default: available).

    Args:
        needed: estimated bytes the job will allocate.
        what: the job in words ("a roadmap of 400,000 nodes, connection distance 2.5").
        hint: how to make it fit ("use fewer --nodes or a shorter --connection-distance").
        limit: bytes allowed; :func:`available_bytes` when None.
    """
    limit = available_bytes() if limit is None else limit
    if needed > limit:
        raise InputError(f"{what} needs about {format_bytes(needed)} of memory, more than the "
                         f"{format_bytes(limit)} available; {hint}")
