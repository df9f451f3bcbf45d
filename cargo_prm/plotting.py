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


def save_png(fig, target: str | Path, tight_box: bool = False) -> None:
    """Lay out ``fig``, render it to PNG in memory, write it atomically and close it.

    ``tight_box``: keep the figure's own layout and let the saved box grow to take in artists
    outside the axes (legends below them) instead of ``tight_layout``."""
    plt = pyplot()
    if not tight_box:
        fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", bbox_inches="tight" if tight_box else None)
    plt.close(fig)
    write_bytes_atomic(target, buffer.getvalue())
