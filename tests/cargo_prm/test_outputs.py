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
