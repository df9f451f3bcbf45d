"""``cargo-prm urban plan --local-planner rl`` and ``cargo-prm urban fly-sim`` end to end on a
small scene (seconds), and their bad inputs."""

import csv
import json

import numpy as np
import pytest
import trimesh

from cargo_prm.missions import read_mission
from cargo_prm.roadmap import Roadmap
from tests.cli_helpers import one_line, run

pytestmark = pytest.mark.usefixtures("one_torch_thread")

@pytest.fixture(scope="module")
def small_scene(tmp_path_factory):
    """A 40 m square lot with one 30 m tower in the middle, geo-referenced, Z-up."""
    folder = tmp_path_factory.mktemp("scene")
    parts = []
    for lo, hi in (((-20, -20, 0), (-19, -19, 1)), ((19, 19, 0), (20, 20, 1)),
                   ((-3, -3, 0), (3, 3, 30))):
        box = trimesh.creation.box(extents=np.subtract(hi, lo))
        box.apply_translation(np.add(lo, hi) / 2)
        parts.append(box)
    mesh = trimesh.util.concatenate(parts)
    path = folder / "lot.obj"
    mesh.export(path)
    (folder / "lot.json").write_text(json.dumps({
        "up": "z", "origin": {"lat": 47.39, "lon": 8.515, "alt": 410.0},
        "default_start": [-15.0, -15.0, 20.0], "default_goal": [15.0, 15.0, 20.0]}))
    return path


def _plan(capsys, scene, tmp_path, *extra):
    return run(capsys, "urban", "plan", "--scene", str(scene), "--alt-band", "10,30",
               "--nodes", "60", "--connection-distance", "15", "--local-planner", "rl",
               "--rollouts", "2", "--no-shield", "--quiet", *extra)


def test_rl_plan_writes_mission_roadmap_and_picture_then_fly_sim_flies_it(
        small_scene, tmp_path, capsys):
    out, plot, roadmap = tmp_path / "m.plan", tmp_path / "p.png", tmp_path / "r.npz"
    code, text, err = _plan(capsys, small_scene, tmp_path, "--out", str(out), "--plot",
                            str(plot), "--roadmap", str(roadmap))
    assert code == 0, err
    assert "PRM-RL" in text and "success probability" in text
    assert plot.read_bytes()[:4] == b"\x89PNG"
    loaded = Roadmap.load(roadmap)
    assert loaded.directed and loaded.n_edges > 0
    lengths = np.linalg.norm(np.diff(loaded.nodes[loaded.edges], axis=1)[:, 0], axis=1)
    assert lengths.max() <= 15.0 + 1e-9  # no edge longer than the connection distance
    assert np.all(loaded.success_rate >= 0.9)  # 2 of 2 rollouts at threshold 0.9
    mission = read_mission(out)
    assert [it.kind.value for it in mission.items][0] == "takeoff"
    # the same roadmap is reused (no rollouts of roadmap edges), other mission formats
    code, text, err = _plan(capsys, small_scene, tmp_path, "--out", str(tmp_path / "m.kml"),
                            "--roadmap", str(roadmap), "--no-smooth", "--objective",
                            "reliability")
    assert code == 0 and "loaded from" in text, err
    # fly the mission
    telemetry, picture = tmp_path / "t.csv", tmp_path / "f.png"
    code, text, err = run(capsys, "urban", "fly-sim", str(out), "--scene", str(small_scene),
                          "--runs", "2", "--csv", str(telemetry), "--plot", str(picture),
                          "--no-shield", "--quiet")
    assert code == 0, text + err
    assert "2 of 2 arrived at rest" in text
    rows = list(csv.DictReader(telemetry.open()))
    assert {r["run"] for r in rows} == {"0", "1"}
    heights = np.array([float(r["height_m"]) for r in rows])
    assert heights.min() >= 10.0 and heights.max() <= 30.0  # the mission's band
    swing = np.array([float(r["swing_deg"]) for r in rows])
    assert swing.max() < 10.0
    last = [r for r in rows if r["run"] == "0"][-1]
    goal = np.array([15.0, 15.0, 20.0])
    here = np.array([float(last[k]) for k in ("x_m", "y_m", "z_m")])
    assert np.linalg.norm(here - goal) < 0.5 and float(last["speed_mps"]) < 0.3
    assert picture.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args,message", [
    (["--rollouts", "5"], "only apply with --local-planner rl"),
    (["--local-planner", "rl", "--threshold", "1.5"], "threshold must lie in"),
    (["--local-planner", "rl", "--rollouts", "0"], "positive|at least"),
    (["--local-planner", "rl", "--policy", "/nope/policy"], "needs"),
    (["--local-planner", "bogus"], "invalid choice"),
    (["--validation", "lazy"], "only apply with --local-planner rl"),
    (["--workers", "2"], "only apply with --local-planner rl"),
    (["--local-planner", "rl", "--connection-distance", "80"], "longer than the 60 m"),
    (["--local-planner", "rl", "--min-reliability", "0.9", "--objective", "reliability"],
     "use it with --objective cost"),
    (["--local-planner", "rl", "--min-reliability", "1.5"], "expected a number in"),
    (["--local-planner", "rl", "--workers", "0"], "positive|at least"),
    (["--local-planner", "rl", "--ray-address", "nohost"], "is not HOST:PORT"),
])
def test_plan_bad_rl_settings(small_scene, tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "urban", "plan", "--scene", str(small_scene), "--nodes", "10",
                       "--out", "m.plan", *args)
    assert code == 2, err
    assert pytest.importorskip("re").search(message, one_line(err))
    assert not list(tmp_path.iterdir())


def test_fly_sim_bad_input(small_scene, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "urban", "fly-sim", "nope.plan", "--scene", str(small_scene))
    assert code == 2 and "does not exist" in one_line(err)
    code, _, err = run(capsys, "urban", "fly-sim", "nope.plan", "--csv", "t.txt")
    assert code == 2 and "must end in .csv" in one_line(err)
    # a mission planned elsewhere: its waypoints lie outside this scene
    from cargo_prm.missions import mission_from_enu_path, write_mission

    far = mission_from_enu_path(np.array([[500.0, 0.0, 12.0], [510.0, 0.0, 12.0]]),
                                (47.39, 8.515, 410.0))
    write_mission(tmp_path / "far.plan", far)
    code, _, err = run(capsys, "urban", "fly-sim", "far.plan", "--scene", str(small_scene),
                       "--csv", "t.csv")
    assert code == 2 and "outside the scene" in one_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["far.plan"]
