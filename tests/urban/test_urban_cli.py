"""``cargo-prm urban plan`` and ``cargo-prm mission`` end to end, and their bad inputs."""

import json

import numpy as np
import pytest

from cargo_prm.missions import read_mission
from cargo_prm.resources import scenes_dir
from tests.cli_helpers import one_line, run

DOWNTOWN = str(scenes_dir() / "urban" / "downtown.glb")
BLOCK = str(scenes_dir() / "urban" / "training_block.glb")


def test_plan_on_downtown_writes_a_flyable_mission(tmp_path, capsys):
    out, plot = tmp_path / "m.plan", tmp_path / "p.png"
    code, text, err = run(capsys, "urban", "plan", "--scene", DOWNTOWN, "--nodes", "1500",
                          "--connection-distance", "150", "--out", str(out), "--plot", str(plot),
                          "--hold", "5")
    assert code == 0, err
    mission = read_mission(out)
    kinds = [it.kind.value for it in mission.items]
    assert kinds[0] == "takeoff" and kinds[-2:] == ["hold", "land"]
    meta = json.loads((scenes_dir() / "urban" / "downtown.json").read_text())
    enu = mission.to_enu((47.3769, 8.5417, 408.0))
    assert np.allclose(enu[0], meta["default_start"], atol=0.01)
    assert np.allclose(enu[-3], meta["default_goal"], atol=0.01)
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert "path" in text and "query" in text


def test_geodetic_endpoints_and_every_mission_format(tmp_path, capsys):
    from cargo_prm.missions.geo import enu_to_geodetic

    lat, lon, alt = enu_to_geodetic(-36.0, -36.0, 15.0, 47.39, 8.515, 410.0)  # a street corner
    for suffix in (".waypoints", ".kml", ".geojson"):
        out = tmp_path / f"m{suffix}"
        code, _, err = run(capsys, "urban", "plan", "--scene", BLOCK, "--nodes", "300",
                           "--connection-distance", "30", f"--start-geo={lat},{lon},{alt}",
                           "--goal", "36,36,20", "--out", str(out), "--finish", "rtl")
        assert code == 0, err
        mission = read_mission(out)
        assert mission.items[0].lat == pytest.approx(float(lat), abs=1e-7)
        assert mission.items[0].alt == pytest.approx(15.0, abs=0.01)
        assert mission.items[-1].kind.value == "rtl"


@pytest.mark.parametrize("args,message", [
    (["--scene", "/nope/city.glb"], "does not exist"),
    (["--scene", "{text}"], "not a readable mesh|empty"),
    (["--scene", "{empty}"], "empty|readable"),
    (["--start", "{inside}", "--goal", "0,0,30"], "inside a building"),
    (["--goal", "0,0,500", "--start=-600,-600,30"], "over the ceiling"),
    (["--goal", "0,0,2", "--start=-600,-600,30"], "under the floor"),
    (["--out", "mission.docx"], "must end in"),
    (["--alt-band", "50,20"], "altitude band"),
    (["--start", "1,2"], "E,N,U"),
    (["--start", "0,0,30"], "give both"),
])
def test_bad_input_one_line_exit_2_no_output(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "junk").mkdir()
    text = tmp_path / "junk" / "city.obj"
    text.write_text("hello\n")
    empty = tmp_path / "junk" / "empty.stl"
    empty.write_bytes(b"")
    for sidecar in ("city.json", "empty.json"):
        (tmp_path / "junk" / sidecar).write_text('{"up": "z"}')
    from urban.scene import load_scene

    scene = load_scene(DOWNTOWN)
    big = scene.buildings()[0]
    inside = big.bounds.mean(axis=0)
    inside[2] = 15.0
    fill = {"{text}": str(text), "{empty}": str(empty),
            "{inside}": ",".join(f"{v:.2f}" for v in inside)}
    argv = ["urban", "plan", "--nodes", "200", "--out", "m.plan"]
    argv += [fill.get(a, a) for a in args]
    if "--out" in args:
        argv = ["urban", "plan", "--nodes", "200"] + [fill.get(a, a) for a in args]
    code, _, err = run(capsys, *argv)
    assert code == 2, err
    assert pytest.importorskip("re").search(message, one_line(err))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk"]


def test_mission_convert_and_info(tmp_path, capsys):
    plan = tmp_path / "m.plan"
    assert run(capsys, "urban", "plan", "--scene", BLOCK, "--nodes", "300",
               "--connection-distance", "30", "--out", str(plan))[0] == 0
    for suffix in (".waypoints", ".kml", ".geojson", ".plan"):
        target = tmp_path / f"c{suffix}"
        code, out, err = run(capsys, "mission", "convert", str(plan), str(target))
        assert code == 0, err
        assert read_mission(target).close_to(read_mission(plan))
    code, out, _ = run(capsys, "mission", "info", str(tmp_path / "c.kml"))
    assert code == 0 and "takeoff" in out and "home" in out


def test_mission_commands_refuse_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan", "mission": {"items": [')
    code, _, err = run(capsys, "mission", "info", str(bad))
    assert code == 2 and "not a readable" in one_line(err)
    good = tmp_path / "g.waypoints"
    good.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t400\t1\n1\t0\t3\t22\t0\n")
    code, _, err = run(capsys, "mission", "convert", str(good), str(tmp_path / "x.kml"))
    assert code == 2 and "expected 12 fields" in one_line(err)
    assert not (tmp_path / "x.kml").exists()
    code, _, err = run(capsys, "mission", "convert", str(good), str(tmp_path / "x.doc"))
    assert code == 2 and "unknown extension" in one_line(err)


def test_eval_controller_prints_a_table_and_writes_a_picture(tmp_path, capsys):
    plot, table = tmp_path / "flight.png", tmp_path / "eval.json"
    code, out, err = run(capsys, "urban", "eval-controller", "--controller", "all", "--tasks",
                         "6", "--reference-tasks", "2", "--plot", str(plot), "--json", str(table))
    assert code == 0, err
    rows = json.loads(table.read_text())["baseline"]["rows"]
    assert [r["controller"] for r in rows] == ["rl", "rl-net", "pd", "pd+shield", "mpc",
                                               "tracker"]
    mpc, tracker = rows[4], rows[5]
    assert mpc["success"] >= 5 / 6 and mpc["violations"] == 0
    assert mpc["mpc"]["solves"] > 6 * 20 and mpc["solve_ms"] > 0  # one QP per flight and step
    assert "QP solves, one per flight and control step" in out
    assert tracker["success"] >= 5 / 6 and tracker["solve_ms"] > 0
    assert tracker["time_vs_optimum"] > 1.0  # slower than the full-bound reference it plans under
    assert rows[2]["violations"] >= 5  # the naive PD swings past the bound
    assert 0.0 <= rows[0]["shield_interventions"] < 0.5  # the shielded policy reports its share
    assert "shield_interventions" not in rows[1]  # the network alone has no shield
    assert rows[3]["shield_interventions"] > rows[0]["shield_interventions"]
    assert "the shield replaced" in out
    assert plot.read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(capsys, "urban", "eval-controller", "--policy", str(tmp_path / "none"),
                       "--controller", "rl", "--tasks", "2", "--plot", str(plot))
    assert code == 2 and "needs" in one_line(err)


def test_eval_controller_conditions_wind_and_declared_seeds(tmp_path, capsys):
    plot, table = tmp_path / "flight.png", tmp_path / "eval.json"
    code, out, err = run(capsys, "urban", "eval-controller", "--condition", "moving-start",
                         "--controller", "rl-net", "--tasks", "4", "--seeds", "selection",
                         "--wind", "2.5", "--plot", str(plot), "--json", str(table))
    assert code == 0, err
    report = json.loads(table.read_text())
    entry = report["moving-start"]
    assert entry["seed_set"] == "selection" and entry["task"]["wind_max"] == 2.5
    row = entry["rows"][0]
    assert row["tasks"] == 4 and {"timeouts", "band_violations", "violations"} <= set(row)
    code, out, err = run(capsys, "urban", "eval-controller", "--condition", "pass-through",
                         "--controller", "tracker,mpc,pd", "--tasks", "2", "--seed", "7",
                         "--plot", str(plot), "--json", str(table))
    assert code == 0, err
    assert "(training set)" in out and "skipping  tracker" in out
    assert [r["controller"] for r in json.loads(table.read_text())["pass-through"]["rows"]] \
        == ["mpc", "pd"]
    code, _, err = run(capsys, "urban", "eval-controller", "--controller", "rl,lqr")
    assert code == 2 and "unknown controller 'lqr'" in err
    code, _, err = run(capsys, "urban", "eval-controller", "--wind", "-1", "--tasks", "2")
    assert code == 2


def test_geodetic_point_amsl_hint_outside_scene_and_early_output_check(tmp_path, capsys):
    from cargo_prm.missions.geo import enu_to_geodetic

    lat, lon, _ = enu_to_geodetic(-36.0, -36.0, 0.0, 47.39, 8.515, 410.0)
    code, out, err = run(capsys, "urban", "plan", "--scene", BLOCK, "--nodes", "100",
                         f"--start-geo={lat},{lon},30", "--goal", "36,36,20")
    line = one_line(err)
    assert code == 2 and "altitude 30 m is above mean sea level (AMSL)" in line
    assert "ground here is at 410.0 m AMSL" in line and "under the floor of 10 m" in line
    assert "give an altitude of 420-530 m" in line
    lat, lon, alt = enu_to_geodetic(-30.0, -30.0, 190.0, 47.39, 8.515, 410.0)
    code, out, err = run(capsys, "urban", "plan", "--scene", BLOCK, "--nodes", "100",
                         f"--start-geo={lat},{lon},{alt}", "--goal", "36,36,20")
    line = one_line(err)
    assert code == 2 and "is above mean sea level (AMSL)" in line
    assert "190.0 m above ground, over the ceiling of 120 m" in line
    assert "give an altitude of 420-530 m" in line
    code, _, err = run(capsys, "urban", "plan", "--scene", BLOCK, "--nodes", "100",
                       "--start-geo=48.0,9.0,430", "--goal", "36,36,20")
    line = one_line(err)
    assert code == 2 and "is outside the scene" in line and "above ground" not in line
    code, out, err = run(capsys, "urban", "eval-controller", "--tasks", "2", "--json",
                         str(tmp_path / "no" / "t.json"))
    assert code == 2 and "does not exist" in one_line(err) and "flying" not in out


def test_urban_plan_progress_header_first_and_roadmap_reuse(tmp_path, capsys):
    rm = tmp_path / "rm.npz"
    argv = ["urban", "plan", "--scene", BLOCK, "--start=-36,-36,15", "--goal", "36,36,20",
            "--connection-distance", "30"]
    code, out, err = run(capsys, *argv, "--nodes", "300", "--roadmap", str(rm))
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("scene") and lines[2].startswith("settings  300 nodes")
    assert lines[3].startswith("roadmap   300 nodes")
    code, _, err = run(capsys, *argv, "--nodes", "301", "--roadmap", str(rm))
    assert code == 2 and "holds a roadmap with 300 nodes" in one_line(err)


def test_urban_help_gives_unit_and_default_of_every_option(capsys):
    from cargo_prm.cli import main

    for argv in (["urban", "plan"], ["urban", "eval-controller"]):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        text = capsys.readouterr().out
        for block in text.split("options:")[1].split("\n  -")[1:]:
            name = block.split()[0]
            if name in ("h,", "-quiet"):
                continue
            assert "default" in block, f"{argv} -{name} has no default in its help"


def test_eval_controller_refuses_a_batch_too_big_for_memory(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "urban", "eval-controller", "--tasks", "1000000000")
    line = one_line(err)
    assert code == 2, err
    assert "flying 1,000,000,000 tasks as one batch needs about" in line
    assert "available; use fewer --tasks" in line and "flying" not in out
    assert list(tmp_path.iterdir()) == []
