"""Output paths checked before the work starts: a long run must not end in "cannot write"."""

from __future__ import annotations

import os
from pathlib import Path

from cargo_prm.errors import InputError


def check_writable(path: str | os.PathLike[str], what: str = "output") -> Path:
    """``path``'s folder exists and is writable, and ``path`` is not a folder; returns ``path``.

    Raises :class:`InputError` naming the option's ``what`` and the fix."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise InputError(f"{what} {target} is a folder; give a file name inside it")
    if not folder.is_dir():
        raise InputError(f"{what} {target}: folder {folder} does not exist; create it first "
                         "or choose another path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{what} {target}: folder {folder} is not writable; choose another "
                         "path")
    if target.exists() and not os.access(target, os.W_OK):
        raise InputError(f"{what} {target} exists and is read-only; choose another path")
    return target
