"""Argument types and a parser whose errors are one line and exit with code 2."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reports a usage error in one line (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(2)


def _number(text: str, kind: type, minimum: float, strict: bool):
    """Parse ``text`` as ``kind`` (int or float), finite and > (strict) or >= ``minimum``."""
    try:
        value = kind(text)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    ok = math.isfinite(value) and (value > minimum if strict else value >= minimum)
    if not ok:
        if kind is int:
            need = f"at least {minimum + 1}" if strict else f"at least {minimum}"
        else:
            need = "a positive finite number" if strict else "a non-negative finite number"
        raise argparse.ArgumentTypeError(f"{text!r} must be {need}")
    return value


def positive_int(text: str) -> int:
    return _number(text, int, 0, strict=True)


def non_negative_int(text: str) -> int:
    return _number(text, int, 0, strict=False)


def positive_float(text: str) -> float:
    return _number(text, float, 0.0, strict=True)


def non_negative_float(text: str) -> float:
    return _number(text, float, 0.0, strict=False)


def vector(dim: int, what: str = "X,Y"):
    """Type for a comma-separated vector of ``dim`` finite numbers, e.g. ``3,4.5``."""

    def parse(text: str) -> np.ndarray:
        parts = [p for p in text.replace(" ", "").split(",")]
        try:
            values = np.array([float(p) for p in parts])
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} (numbers)") from None
        if values.size != dim or not np.all(np.isfinite(values)):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}: {dim} finite numbers")
        return values

    parse.__name__ = what
    return parse


def unit_fraction(text: str) -> float:
    """A number in (0, 1] (a probability or a share), else argparse's one-line error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not (0.0 < value <= 1.0):
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return value


def add_reliability_and_ray_arguments(parser: argparse.ArgumentParser, prefix: str) -> None:
    """PRM-RL's ``--min-reliability P`` and its edge validation's ``--workers N`` /
    ``--ray-address ADDR`` (one or the other); ``prefix`` starts each help text (e.g.
    "with rl:")."""
    parser.add_argument("--min-reliability", type=unit_fraction, metavar="P",
                        help=f"{prefix} the fastest path whose success probability (product of "
                        "the edges' success rates) is at least P (default: no floor)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help=f"{prefix} roll out edges on a local Ray with N workers (default: "
                       "this process alone)")
    where.add_argument("--ray-address", metavar="ADDR",
                       help=f"{prefix} roll out edges on the running Ray cluster at ADDR "
                       "(HOST:PORT, ray://HOST:PORT or auto; default: none)")


def add_quiet_argument(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress bar or progress lines (results are still printed)."""
    parser.add_argument("--quiet", action="store_true",
                        help="show no progress (bar on a terminal, else a line every 5 s); "
                             "results are still printed")


def progress_of(args: argparse.Namespace):
    """The :class:`cargo_prm.progress.Progress` a command's ``--quiet`` asks for."""
    from cargo_prm.progress import Progress

    return Progress(quiet=bool(getattr(args, "quiet", False)))
