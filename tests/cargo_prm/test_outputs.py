"""Outputs checked before the work, written all together or not at all; SIGTERM cleans up."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cargo_prm.errors import InputError
from cargo_prm.outputs import OutputFiles, check_writable

ROOT = Path(__file__).resolve().parents[2]


def test_missing_folder_folder_target_and_duplicates_are_refused(tmp_path):
    with pytest.raises(InputError, match="folder .*nodir does not exist"):
        OutputFiles(out=tmp_path / "good.csv", plot=tmp_path / "nodir" / "x.png")
    with pytest.raises(InputError, match="is a folder"):
        check_writable(tmp_path, "--out")
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="is not a folder"):
        check_writable(tmp_path / "f" / "x.png")
    with pytest.raises(InputError, match="--out and --plot both write"):
        OutputFiles(out=tmp_path / "a.png", plot=tmp_path / "a.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_read_only_folder_is_refused(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir(mode=0o555)
    with pytest.raises(InputError, match="read-only"):
        check_writable(folder / "x.csv")


def test_read_only_folder_message(tmp_path, monkeypatch):
    """As root (CI) the permission check is os.access's verdict; its refusal reads so."""
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != tmp_path)
    with pytest.raises(InputError, match=f"folder {tmp_path} is read-only"):
        check_writable(tmp_path / "x.csv")


def test_read_only_filesystem_is_named_so_even_for_root(tmp_path, monkeypatch):
    """EROFS stops root too; the probe (statvfs's read-only flag) is faked at the os seam, so
    the real check_writable path runs for any user."""
    real = os.statvfs

    class Flags:
        def __init__(self, path):
            self.f_flag = real(path).f_flag | (os.ST_RDONLY if Path(path) == tmp_path else 0)

    monkeypatch.setattr(os, "statvfs", Flags)
    with pytest.raises(InputError, match=f"folder {tmp_path} is on a read-only filesystem"):
        check_writable(tmp_path / "x.csv")
    check_writable(tmp_path.parent / "x.csv")  # another folder is writable


def test_read_only_mount_is_refused(tmp_path):
    """A real read-only tmpfs mount where this user may mount one (root in CI containers)."""
    folder = tmp_path / "ro"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(folder)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        with pytest.raises(InputError, match="read-only filesystem"):
            OutputFiles(out=folder / "x.csv")
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_failed_rename_in_commit_restores_every_target(tmp_path, monkeypatch):
    first, second, third = tmp_path / "a.csv", tmp_path / "b.png", tmp_path / "c.json"
    first.write_text("old a\n")
    third.write_text("old c\n")
    real = os.replace

    def fail_on_third(src, dst):
        if Path(dst) == third:
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_third)
    with pytest.raises(OSError, match="No space"):
        with OutputFiles(out=first, plot=second, json=third) as outputs:
            for name in ("out", "plot", "json"):
                outputs.staged(name).write_text(f"new {name}\n")
            outputs.commit()
    assert first.read_text() == "old a\n" and third.read_text() == "old c\n"
    assert not second.exists()  # it did not exist before the commit
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "c.json"]  # no leftovers
    monkeypatch.setattr(os, "replace", real)
    with OutputFiles(out=first, json=third) as outputs:
        outputs.staged("out").write_text("new a\n")
        outputs.staged("json").write_text("new c\n")
        assert outputs.commit() == [first, third]
    assert first.read_text() == "new a\n" and third.read_text() == "new c\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "c.json"]


def test_commit_writes_all_and_a_failure_leaves_every_target_as_it_was(tmp_path):
    old = tmp_path / "old.csv"
    old.write_text("previous\n")
    with OutputFiles(out=old, plot=tmp_path / "p.png") as outputs:
        outputs.staged("out").write_text("new\n")
        outputs.staged("plot").write_bytes(b"png")
        assert old.read_text() == "previous\n" and not (tmp_path / "p.png").exists()
        outputs.commit()
    assert old.read_text() == "new\n" and (tmp_path / "p.png").read_bytes() == b"png"
    mode = (tmp_path / "p.png").stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # not mkstemp's 0600
    with pytest.raises(RuntimeError):
        with OutputFiles(out=old, plot=tmp_path / "q.png") as outputs:
            outputs.staged("out").write_text("half\n")
            raise RuntimeError("plot failed")
    assert old.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv", "p.png"]


def test_sigterm_during_a_save_removes_staged_and_temporary_files(tmp_path):
    """A real `roadmap build` gets SIGTERM while numpy writes the archive: exit 143, no file."""
    script = f"""
import os, signal, sys
import numpy as np
real = np.savez_compressed
def dying(handle, **arrays):
    handle.write(b"partial" * 1000)
    handle.flush()
    os.kill(os.getpid(), signal.SIGTERM)
    real(handle, **arrays)
np.savez_compressed = dying
from cargo_prm.cli import main
sys.exit(main(["roadmap", "build", "--nodes", "100", "--out", {str(tmp_path / 'r.npz')!r}]))
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert result.returncode == 143, result.stderr
    assert "terminated" in result.stderr and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []
