"""A command's output files: checked before the work starts, all written or none.

``OutputFiles`` first checks every target (its folder exists, is a folder and is writable; the
target itself is not a folder), so a run fails in its first second rather than after minutes of
planning. Writers then write to a hidden staging file beside each target (same suffix, so writers
that pick the format by extension still work); :meth:`OutputFiles.commit` renames the staged
files onto their targets once everything is written. A run that fails before the commit (an
error, Ctrl-C, SIGTERM) removes its staged files and leaves every target as it was::

    with OutputFiles(out=args.out, plot=args.plot) as outputs:
        ...                                         # the long work
        write_path(outputs.staged("out"), path)     # staged, not yet visible
        save_png(fig, outputs.staged("plot"))
        outputs.commit()                            # all targets appear together
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from cargo_prm.atomic import _target_mode
from cargo_prm.errors import InputError


def check_writable(target: str | os.PathLike[str], what: str = "output") -> Path:
    """Raise :class:`InputError` unless ``target`` can be written: its folder exists, is a
    writable folder, and ``target`` is not itself a folder. Returns ``target`` as a Path."""
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise InputError(f"{what} {target} is a folder; give a file name inside it")
    if not folder.exists():
        raise InputError(f"cannot write {what} {target}: folder {folder} does not exist; "
                         "create it first or choose another path")
    if not folder.is_dir():
        raise InputError(f"cannot write {what} {target}: {folder} is not a folder")
    if _read_only_filesystem(folder):
        raise InputError(f"cannot write {what} {target}: folder {folder} is on a read-only "
                         "filesystem (mounted read-only); choose a folder on a writable disk")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {what} {target}: folder {folder} is read-only for this "
                         "user; choose a writable folder")
    if target.exists() and not os.access(target, os.W_OK):
        # os.replace would still succeed in a writable folder, but the user protected the file
        raise InputError(f"cannot write {what} {target}: the file is read-only; remove it or "
                         "choose another name")
    return target


def _read_only_filesystem(folder: Path) -> bool:
    """True when ``folder`` lies on a filesystem mounted read-only (writes fail with EROFS for
    every user, root included)."""
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):  # no statvfs (Windows): the access check decides
        return False


def _keep_aside(target: Path) -> Path:
    """A hidden hard link (a copy where links are not supported) to ``target`` in its folder,
    so the old file can be restored if a later rename of the same commit fails."""
    folder = target.parent if str(target.parent) else Path(".")
    fd, keep = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".old", dir=folder)
    os.close(fd)
    try:
        os.unlink(keep)
        os.link(target, keep)
    except OSError:
        try:
            shutil.copy2(target, keep)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(keep)
            raise
    return Path(keep)


class OutputFiles:
    """The named output files of one run (``None`` targets are skipped).

    Args:
        **targets: option name (e.g. ``out``, ``plot``) -> target path or None.
    """

    def __init__(self, **targets: str | os.PathLike[str] | None) -> None:
        self.targets: dict[str, Path] = {}
        seen: dict[Path, str] = {}
        for name, target in targets.items():
            if target is None:
                continue
            path = check_writable(target, f"--{name.replace('_', '-')}")
            key = Path(os.path.abspath(path))
            if key in seen:
                raise InputError(f"--{seen[key]} and --{name} both write {path}; give each "
                                 "its own file")
            seen[key] = name
            self.targets[name] = path
        self._staged: dict[str, Path] = {}
        self.committed = False

    def __enter__(self) -> OutputFiles:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.committed:
            self.discard()

    def __contains__(self, name: str) -> bool:
        return name in self.targets

    def staged(self, name: str) -> Path:
        """A hidden file beside target ``name`` to write now; it becomes the target on commit."""
        if name not in self.targets:
            raise KeyError(f"no output named {name!r}")
        if name not in self._staged:
            target = self.targets[name]
            folder = target.parent if str(target.parent) else Path(".")
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".part{target.suffix}",
                                       dir=folder)
            os.close(fd)
            os.chmod(tmp, _target_mode(target))  # the target's mode, not mkstemp's 0600
            self._staged[name] = Path(tmp)
        return self._staged[name]

    def commit(self) -> list[Path]:
        """Rename every staged file onto its target; returns the targets written.

        All or none: each existing target is first kept aside (a hidden hard link, or copy, in
        its folder; the target stays visible until replaced); if any rename fails, the targets
        already replaced get their old files back, new targets are removed, and the error is
        raised with every target as it was before.
        """
        aside: dict[str, Path] = {}
        done: list[str] = []
        try:
            for name, tmp in self._staged.items():
                target = self.targets[name]
                if target.exists():
                    aside[name] = _keep_aside(target)
                os.replace(tmp, target)
                done.append(name)
        except BaseException:
            for name in reversed(self._staged):
                target = self.targets[name]
                with contextlib.suppress(OSError):
                    if name in done and name in aside:
                        os.replace(aside[name], target)  # the old file back
                    elif name in done:
                        os.unlink(target)  # it did not exist before
                    elif name in aside:
                        os.unlink(aside[name])  # not replaced: the target is still the old one
            raise
        for keep in aside.values():
            with contextlib.suppress(FileNotFoundError):
                os.unlink(keep)
        written = [self.targets[name] for name in done]
        self._staged.clear()
        self.committed = True
        return written

    def discard(self) -> None:
        """Remove the staged files (the targets stay as they were)."""
        for tmp in self._staged.values():
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        self._staged.clear()
