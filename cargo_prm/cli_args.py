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


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
    return value


def non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a non-negative finite number")
    return value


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
