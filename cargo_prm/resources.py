"""Where the shipped scenes live (``scenes/`` beside the packages, or ``$CARGO_PRM_SCENES``)."""

from __future__ import annotations

import os
from pathlib import Path


def scenes_dir() -> Path:
    """The folder holding ``indoor/`` and ``urban/`` scenes."""
    override = os.environ.get("CARGO_PRM_SCENES")
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[1] / "scenes"
