"""The command line end to end on the shipped maps, and every bad-input case."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cargo_prm.cli import main
from cargo_prm.resources import scenes_dir

ENV2 = str(scenes_dir() / "indoor" / "env2.txt")
OFFICE = str(scenes_dir() / "indoor" / "office.yaml")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_default_run_plans_on_the_default_map(tmp_path, capsys):
    code, out, _ = run(capsys, "indoor", "plan", "--out", str(tmp_path / "p.csv"),
                       "--plot", str(tmp_path / "p.png"))
    assert code == 0
    assert "350 nodes" in out and "path" in out and "query" in out
    rows = (tmp_path / "p.csv").read_text().splitlines()
    assert rows[0] == "index,x,y,node_id"
    first, last = rows[1].split(","), rows[-1].split(",")
    assert (float(first[1]), float(first[2])) == (3.0, 3.0)
    assert (float(last[1]), float(last[2])) == (23.0, 23.0)
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_json_path_with_k_nearest_and_smoothing(tmp_path, capsys):
    code, out, _ = run(capsys, "indoor", "plan", "--map", ENV2, "--start", "23,20",
                       "--goal", "6,4", "--k", "12", "--smooth", "--nodes", "300",
                       "--out", str(tmp_path / "p.json"))
    assert code == 0, out
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["waypoints"][0] == [23.0, 20.0] and doc["waypoints"][-1] == [6.0, 4.0]
    legs = np.diff(np.array(doc["waypoints"]), axis=0)
    assert doc["length"] == pytest.approx(np.linalg.norm(legs, axis=1).sum(), abs=1e-5)
    assert doc["meta"]["robot_radius"] == 0.2


def test_office_long_range_query(tmp_path, capsys):
    code, out, _ = run(capsys, "indoor", "plan", "--map", OFFICE, "--start", "2,18.5",
                       "--goal", "97.5,41.5", "--nodes", "10000", "--connection-distance", "2.5")
    assert code == 0, out
    length = float(out.split("length ")[1].split()[0])
    assert np.hypot(95.5, 23.0) < length < 130  # corridors: a modest detour


def test_roadmap_build_info_and_reuse(tmp_path, capsys):
    rm = str(tmp_path / "rm.npz")
    code, out, _ = run(capsys, "roadmap", "build", "--map", ENV2, "--nodes", "200",
                       "--connection-distance", "3", "--seed", "4", "--out", rm)
    assert code == 0 and "200 nodes" in out
    code, out, _ = run(capsys, "roadmap", "info", rm, "--json")
    info = json.loads(out)
    assert info["nodes"] == 200 and info["connection_distance"] == 3.0 and info["seed"] == 4
    assert info["meta"]["map"] == ENV2
    code, out, _ = run(capsys, "roadmap", "info", rm)
    assert code == 0 and "components" in out
    code, out, _ = run(capsys, "indoor", "plan", "--map", ENV2, "--start", "3,3",
                       "--goal", "23,23", "--roadmap", rm)
    assert code in (0, 1) and f"loaded from {rm}" in out


def test_plan_builds_then_loads_its_roadmap_file(tmp_path, capsys):
    rm = tmp_path / "rm.npz"
    code, out, _ = run(capsys, "indoor", "plan", "--roadmap", str(rm))
    assert code == 0 and "saved to" in out and rm.exists()
    code, out2, _ = run(capsys, "indoor", "plan", "--roadmap", str(rm))
    assert code == 0 and "loaded from" in out2
    assert out.split("path")[-1] == out2.split("path")[-1]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["indoor", "plan", "--map", "/nonexistent/map.txt", "--start", "1,1", "--goal", "2,2"],
         "does not exist"),
        (["indoor", "plan", "--start", "30,3"], "outside the map"),
        (["indoor", "plan", "--start", "0.5,0.5"], "inside an obstacle"),
        (["indoor", "plan", "--goal", "23,24.5"], "inside an obstacle"),
        (["indoor", "plan", "--nodes", "abc"], "not a whole number"),
        (["indoor", "plan", "--nodes", "0"], "at least 1"),
        (["indoor", "plan", "--connection-distance", "-2"], "positive"),
        (["indoor", "plan", "--robot-radius", "nan"], "non-negative"),
        (["indoor", "plan", "--start", "3"], "X,Y"),
        (["indoor", "plan", "--start", "a,b"], "X,Y"),
        (["indoor", "plan", "--k", "3", "--connection-distance", "2"], "not allowed with"),
        (["indoor", "plan", "--map", ENV2], "give --start"),
        (["indoor", "plan", "--out", "path.txt"], "must end in"),
        (["indoor", "plan", "--plot", "plan.jpg"], "must end in"),
        (["roadmap", "build", "--out", "rm.bin"], "must end in .npz"),
        (["indoor", "plan", "--robot-radius", "20"], "occupied"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exit_info:  # argparse usage errors
        code = exit_info.code
    _, err = capsys.readouterr()
    assert code == 2
    assert message in one_line_error(err)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_malformed_map_file(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1\n1 x\n")
    code, _, err = run(capsys, "indoor", "plan", "--map", str(bad), "--start", "0.5,0.5",
                       "--goal", "1.5,0.5")
    assert code == 2 and "not 0 or 1" in one_line_error(err)


def test_no_path_exits_1_with_reason_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "p.csv"
    code, _, err = run(capsys, "indoor", "plan", "--connection-distance", "1", "--out", str(out))
    assert code == 1
    assert "not connected" in one_line_error(err) or "no roadmap node" in err
    assert not out.exists()


def test_roadmap_for_another_map_or_corrupt_file(tmp_path, capsys):
    rm = str(tmp_path / "rm.npz")
    assert run(capsys, "roadmap", "build", "--map", ENV2, "--nodes", "50", "--out", rm)[0] == 0
    env1 = str(scenes_dir() / "indoor" / "env1.txt")
    code, _, err = run(capsys, "indoor", "plan", "--map", env1, "--start", "3,3",
                       "--goal", "23,23", "--roadmap", rm)
    assert code == 2 and "another map" in one_line_error(err)
    (tmp_path / "rm.npz").write_bytes(b"PK\x03\x04 truncated")
    code, _, err = run(capsys, "roadmap", "info", rm)
    assert code == 2 and "not a readable roadmap" in one_line_error(err)


def test_console_script_runs_without_traceback(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "cargo_prm.cli", "indoor", "plan", "--start", "0.5,0.5"],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "inside an obstacle" in result.stderr
    result = subprocess.run([sys.executable, "-m", "cargo_prm.cli", "--help"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "indoor" in result.stdout and "roadmap" in result.stdout


def test_outputs_are_checked_before_the_work_and_written_together(tmp_path, capsys,
                                                                  monkeypatch):
    good = tmp_path / "good.csv"
    code, out, err = run(capsys, "indoor", "plan", "--out", str(good), "--plot",
                         str(tmp_path / "nodir" / "x.png"))
    assert code == 2 and "nodir does not exist" in one_line_error(err)
    assert out == ""  # refused before the map was even loaded
    assert list(tmp_path.iterdir()) == []
    # a failure after the path is written (here: the picture) leaves neither file
    import indoor.plot

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(indoor.plot, "plot_plan", broken)
    monkeypatch.setenv("CARGO_PRM_DEBUG", "")
    code, _, err = run(capsys, "indoor", "plan", "--out", str(good), "--plot",
                       str(tmp_path / "x.png"))
    assert code == 3 and "disk full" in err
    assert list(tmp_path.iterdir()) == []


def test_roadmap_file_with_other_settings_is_refused_or_rebuilt(tmp_path, capsys):
    from cargo_prm.roadmap import Roadmap

    rm = tmp_path / "rm.npz"
    assert run(capsys, "indoor", "plan", "--roadmap", str(rm), "--nodes", "300")[0] == 0
    code, _, err = run(capsys, "indoor", "plan", "--roadmap", str(rm), "--nodes", "400",
                       "--connection-distance", "4")
    line = one_line_error(err)
    assert code == 2 and "holds a roadmap with 300 nodes, connection distance 3" in line
    assert "not the 400 nodes, connection distance 4 asked for; add --rebuild" in line
    code, out, _ = run(capsys, "indoor", "plan", "--roadmap", str(rm))  # options left out
    assert code == 0 and "300 nodes" in out and "loaded from" in out
    code, out, _ = run(capsys, "indoor", "plan", "--roadmap", str(rm), "--nodes", "400",
                       "--rebuild")
    assert code == 0 and "saved to" in out
    assert Roadmap.load(rm).n_nodes == 400
    code, _, err = run(capsys, "indoor", "plan", "--roadmap", str(rm), "--k", "5")
    assert code == 2 and "connection distance 3" not in err and "no k" in err


def test_map_folder_photo_warning_and_memory_refusal(tmp_path, capsys):
    code, _, err = run(capsys, "indoor", "plan", "--map", str(tmp_path), "--start", "1,1",
                       "--goal", "2,2")
    assert code == 2 and "is a folder, not a map file" in one_line_error(err)
    from PIL import Image

    rng = np.random.default_rng(0)
    photo = rng.integers(40, 230, size=(60, 80, 3), dtype=np.uint8)  # a noisy "photograph"
    photo[:, :5] = 255
    Image.fromarray(photo).save(tmp_path / "photo.png")
    code, _, err = run(capsys, "indoor", "plan", "--map", str(tmp_path / "photo.png"),
                       "--start", "1,1", "--goal", "2,2", "--robot-radius", "0", "--nodes", "50")
    assert "warning: map" in err and "looks like a photograph" in err
    assert "of its cells count as occupied" in err
    code, _, err = run(capsys, "indoor", "plan", "--map", OFFICE, "--start", "2,18.5",
                       "--goal", "97.5,41.5", "--nodes", "1000000000")
    assert code == 2 and "needs about" in one_line_error(err) and "available" in err


def test_help_gives_unit_and_default_of_every_option(capsys):
    for argv in (["indoor", "plan"], ["roadmap", "build"]):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        text = capsys.readouterr().out
        blocks = text.split("options:")[1].split("\n  -")[1:]
        for block in blocks:
            name = block.split()[0]
            if name in ("h,", "-quiet"):
                continue
            assert "default" in block or "required" in block, f"{argv} --{name}: no default"
