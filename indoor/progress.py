"""Progress display for long indoor jobs (roadmap builds, evaluations, training).

One helper, :func:`progress_bar`, so that it can switch to the core's progress module when that
lands. On a terminal: a tqdm bar with rate and ETA. Otherwise: a plain line every ``every_s``
seconds (and at the end) with done/total, rate and ETA.
"""

from __future__ import annotations

import sys
import time


class _PlainLines:
    def __init__(self, total: int, desc: str, unit: str, every_s: float, stream) -> None:
        self.total, self.desc, self.unit, self.every_s = total, desc, unit, every_s
        self.n, self.t0, self.last, self.stream = 0, time.perf_counter(), 0.0, stream

    def update(self, k: int = 1) -> None:
        self.n += k
        now = time.perf_counter() - self.t0
        if now - self.last >= self.every_s:
            self.last = now
            self._line(now)

    def _line(self, now: float) -> None:
        rate = self.n / now if now > 0 else 0.0
        eta = (self.total - self.n) / rate if rate > 0 and self.total else 0.0
        total = f"/{self.total}" if self.total else ""
        print(f"{self.desc}: {self.n}{total} {self.unit}s, {rate:.1f} {self.unit}/s, "
              f"ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        self._line(time.perf_counter() - self.t0)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress_bar(total: int, desc: str, unit: str = "it", every_s: float = 10.0,
                 stream=None):
    """A progress display with ``update(k)`` and ``close()`` (also a context manager)."""
    stream = sys.stderr if stream is None else stream
    if hasattr(stream, "isatty") and stream.isatty():
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit=unit, file=stream, mininterval=0.5)
    return _PlainLines(total, desc, unit, every_s, stream)
