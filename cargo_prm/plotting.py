"""Matplotlib helpers shared by the robots' pictures (headless Agg backend, atomic PNGs)."""

from __future__ import annotations

import io
from pathlib import Path

from cargo_prm.atomic import write_bytes_atomic
from cargo_prm.errors import InputError


def pyplot():
    """``matplotlib.pyplot`` on the headless Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def check_png_target(target: str | Path) -> Path:
    target = Path(target)
    if target.suffix.lower() != ".png":
        raise InputError(f"plot output {target} must end in .png")
    return target


def save_png(fig, target: str | Path) -> None:
    """Lay out ``fig``, render it to PNG in memory, write it atomically and close it."""
    plt = pyplot()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    write_bytes_atomic(target, buffer.getvalue())
