"""Missions checked as flown: take-off column, final descent, roof landing (issue 13, failure 4)."""

import json

import numpy as np
import pytest
import trimesh

from cargo_prm import InputError
from cargo_prm.missions import read_mission
from tests.cli_helpers import one_line, run
from tests.urban.conftest import box_scene
from urban.collision import UrbanChecker
from urban.flight_checks import check_landing, check_takeoff

# a 20 m block, and an arcade: a 6 m slab floating 8-14 m above the ground beside it
BOXES = [(0, 0, 0, 20, 20, 20), (30, 0, 8, 50, 20, 14),
         (-100, -100, 0, -99, -99, 1), (100, 100, 0, 101, 101, 1)]


@pytest.fixture(scope="module")
def checker():
    return UrbanChecker(box_scene(BOXES))


def test_home_below_a_start_over_a_roof_is_inside_a_building(checker):
    start = np.array([10.0, 10.0, 30.0])  # a valid waypoint: 10 m over the roof
    assert checker.points_free(start[None])[0]
    with pytest.raises(InputError, match=r"home \(10.0, 10.0, 0.0\).*inside a building"):
        check_takeoff(checker, start)


def test_take_off_under_an_overhang_is_blocked(checker):
    start = np.array([40.0, 10.0, 30.0])  # over the arcade; the ground below is open
    assert checker.points_free(start[None])[0]
    assert not checker.inside(np.array([[40.0, 10.0, 0.05]]))[0]
    with pytest.raises(InputError, match="vertical take-off .* is blocked: a building"):
        check_takeoff(checker, start)
    # beside the block, nearer than the vehicle's radius: blocked too, without a roof below
    with pytest.raises(InputError, match="too close to a building"):
        check_takeoff(checker, np.array([20.5, 10.0, 30.0]))
    home = check_takeoff(checker, np.array([-30.0, 10.0, 30.0]))
    assert np.allclose(home, [-30.0, 10.0, 0.0])


def test_final_descent_onto_a_roof_needs_the_explicit_option(checker):
    goal = np.array([10.0, 10.0, 30.0])
    with pytest.raises(InputError, match="would land on a roof 20.0 m high.*--land-on roof"):
        check_landing(checker, goal)
    assert check_landing(checker, goal, "roof") == pytest.approx(20.0, abs=1e-3)
    with pytest.raises(InputError, match="no roof below"):
        check_landing(checker, np.array([-30.0, 10.0, 30.0]), "roof")
    assert check_landing(checker, np.array([-30.0, 10.0, 30.0])) == 0.0


def _scene_files(tmp_path):
    parts = []
    for b in BOXES:
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        m = trimesh.creation.box(extents=hi - lo)
        m.apply_translation((lo + hi) / 2)
        parts.append(m)
    path = tmp_path / "arcade.ply"
    trimesh.util.concatenate(parts).export(path)
    (tmp_path / "arcade.json").write_text(json.dumps(
        {"up": "z", "origin": {"lat": 60.17, "lon": 24.94, "alt": 10.0},
         "default_start": [-60.0, 10.0, 30.0], "default_goal": [10.0, 10.0, 30.0]}))
    return path


@pytest.mark.parametrize("start,message", [
    ("10,10,30", "inside a building"),
    ("40,10,30", "vertical take-off"),
])
def test_cli_refuses_unflyable_take_offs_before_writing(tmp_path, capsys, start, message):
    scene = _scene_files(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = run(capsys, "urban", "plan", "--scene", str(scene), "--start", start,
                       "--goal=-60,-40,30", "--nodes", "200", "--out", str(out / "m.plan"),
                       "--plot", str(out / "p.png"))
    assert code == 2 and message in one_line(err)
    assert list(out.iterdir()) == []


def test_cli_lands_on_the_roof_only_when_asked(tmp_path, capsys):
    scene = _scene_files(tmp_path)
    out = tmp_path / "m.plan"
    code, _, err = run(capsys, "urban", "plan", "--scene", str(scene), "--nodes", "300",
                       "--connection-distance", "60", "--out", str(out))
    assert code == 2 and "would land on a roof" in one_line(err) and not out.exists()
    code, _, err = run(capsys, "urban", "plan", "--scene", str(scene), "--nodes", "300",
                       "--connection-distance", "60", "--out", str(out), "--land-on", "roof")
    assert code == 0, err
    mission = read_mission(out)
    assert mission.items[-1].kind.value == "land"
    assert mission.items[-1].alt == pytest.approx(20.0, abs=1e-3)  # the roof, above home
    assert mission.fence is not None and mission.fence.max_alt == 120.0


def test_return_to_launch_flies_the_checked_path_back(tmp_path, capsys):
    scene = _scene_files(tmp_path)
    out = tmp_path / "m.plan"
    code, _, err = run(capsys, "urban", "plan", "--scene", str(scene), "--nodes", "300",
                       "--connection-distance", "60", "--start=-60,10,30", "--goal=60,60,30",
                       "--finish", "rtl",
                       "--out", str(out), "--no-smooth")
    assert code == 0, err
    items = read_mission(out).items
    kinds = [it.kind.value for it in items]
    assert kinds[0] == "takeoff" and kinds[-1] == "rtl"
    legs = [(it.lat, it.lon, it.alt) for it in items[:-1]]
    n = (len(legs) + 1) // 2
    assert legs[n - 1:] == legs[:n][::-1]  # the way back retraces the way out


def test_a_scene_without_origin_cannot_write_missions(tmp_path, capsys):
    scene = _scene_files(tmp_path)
    meta = json.loads((tmp_path / "arcade.json").read_text())
    del meta["origin"]
    (tmp_path / "arcade.json").write_text(json.dumps(meta))
    code, _, err = run(capsys, "urban", "plan", "--scene", str(scene), "--goal=-60,-40,30",
                       "--out", str(tmp_path / "m.plan"))
    assert code == 2 and "not geo-referenced" in one_line(err)
