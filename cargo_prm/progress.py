"""Progress of long work: a bar with rate and ETA on a terminal, plain periodic lines otherwise.

A :class:`Progress` is made once per command (``--quiet`` silences it) and handed to the code
doing the work, which opens one :class:`Task` per stage::

    progress = Progress()                       # stderr; a tqdm bar if it is a terminal
    with progress.task("validating edges", total=len(pairs), unit="edges") as task:
        for batch in batches:
            ...
            task.update(len(batch))

On a terminal the bar is tqdm's (count, percentage, rate, ETA), shown once a stage has run for
half a second. Elsewhere (a log file, a pipe, CI) a stage prints one plain line every
``interval_s`` seconds while it runs and a closing line, both only if it runs longer than
``interval_s``: quick stages leave no noise. Progress goes to stderr so that stdout keeps the
command's results. Library code takes ``progress=None`` and then reports nothing.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


def _format_count(value: float) -> str:
    return f"{value:,.0f}"


def _format_rate(rate: float) -> str:
    return f"{rate:,.0f}" if rate >= 100 else f"{rate:,.2g}" if rate < 1 else f"{rate:,.1f}"


def _format_seconds(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class Task:
    """One stage of work with an optional known total; use it as a context manager.

    Attributes:
        label: what is being done ("validating edges").
        total: number of units when known, else None (no percentage or ETA then).
        unit: name of the unit ("edges", "nodes", "flights").
        done: units completed so far.
    """

    def __init__(self, owner: Progress, label: str, total: int | None, unit: str) -> None:
        self.owner = owner
        self.label = label
        self.total = None if total is None else int(total)
        self.unit = unit
        self.done = 0
        self.note = ""
        self._clock = owner.clock
        self._start = self._clock()
        self._last_line = self._start
        self._printed = False
        self._closed = False
        self._bar = None
        if owner.mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=label, unit=f" {unit}", file=owner.stream,
                             delay=0.5, dynamic_ncols=True, unit_scale=False, leave=True)

    def __enter__(self) -> Task:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(failed=exc_type is not None)

    @property
    def elapsed_s(self) -> float:
        return self._clock() - self._start

    def update(self, n: int = 1, note: str | None = None) -> None:
        """Count ``n`` more units done; ``note`` (e.g. "t = 4.2 s") is shown after the count."""
        self.done += int(n)
        if note is not None:
            self.set_note(note)
        if self._bar is not None:
            self._bar.update(int(n))
        elif self.owner.mode == "lines":
            now = self._clock()
            if now - self._last_line >= self.owner.interval_s:
                self._last_line = now
                self._emit(self.status_line())

    def set_note(self, note: str) -> None:
        """Replace the text shown after the count (no new units)."""
        self.note = note
        if self._bar is not None:
            self._bar.set_postfix_str(note, refresh=False)

    def status_line(self) -> str:
        """``label: done/total unit (pct), rate unit/s, ETA`` as a plain line."""
        elapsed = max(self.elapsed_s, 1e-9)
        rate = self.done / elapsed
        parts = [f"{self.label}: {_format_count(self.done)}"]
        if self.total is not None:
            pct = 100.0 * self.done / self.total if self.total else 100.0
            parts[0] += f"/{_format_count(self.total)} {self.unit} ({pct:.0f}%)"
        else:
            parts[0] += f" {self.unit}"
        parts.append(f"{_format_rate(rate)} {self.unit}/s")
        if self.total is not None and rate > 0 and self.done < self.total:
            parts.append(f"ETA {_format_seconds((self.total - self.done) / rate)}")
        else:
            parts.append(f"elapsed {_format_seconds(elapsed)}")
        if self.note:
            parts.append(self.note)
        return ", ".join(parts)

    def close(self, failed: bool = False) -> None:
        """End the stage: a closing line in plain mode if the stage printed or ran long."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            return
        if self.owner.mode != "lines":
            return
        elapsed = self.elapsed_s
        if self._printed or elapsed >= self.owner.interval_s:
            rate = self.done / max(elapsed, 1e-9)
            verdict = "stopped" if failed else "done"
            note = f", {self.note}" if self.note else ""
            self._emit(f"{self.label}: {verdict}, {_format_count(self.done)} {self.unit} in "
                       f"{_format_seconds(elapsed)} ({_format_rate(rate)} {self.unit}/s){note}")

    def _emit(self, line: str) -> None:
        self._printed = True
        print(line, file=self.owner.stream, flush=True)


class Progress:
    """Where and how long work reports its progress.

    Args:
        stream: where progress goes (default: ``sys.stderr`` at the time of the call).
        quiet: report nothing.
        interval_s: seconds between plain lines when ``stream`` is not a terminal.
        terminal: force the bar (True) or plain lines (False); default: ``stream.isatty()``.
        clock: monotonic time source in seconds (tests pass a fake one).
    """

    def __init__(self, stream: TextIO | None = None, quiet: bool = False,
                 interval_s: float = 5.0, terminal: bool | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = float(interval_s)
        self.clock = clock
        if quiet:
            self.mode = "quiet"
        else:
            if terminal is None:
                isatty = getattr(self.stream, "isatty", None)
                terminal = bool(isatty()) if callable(isatty) else False
                terminal = terminal and _columns(self.stream) > 0  # a 0-wide pty: no bar fits
            self.mode = "bar" if terminal else "lines"

    def task(self, label: str, total: int | None = None, unit: str = "items") -> Task:
        """Start a stage; close it (or use ``with``) when it ends."""
        return Task(self, label, total, unit)


def _columns(stream) -> int:
    """Width of the terminal behind ``stream`` (0 when unknown, e.g. a pty without a size)."""
    import os

    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


def silent() -> Progress:
    """A :class:`Progress` that reports nothing (what library code uses without one)."""
    return Progress(quiet=True)


def resolve(progress: Progress | None) -> Progress:
    """``progress`` itself, or a silent one for ``None``."""
    return silent() if progress is None else progress
