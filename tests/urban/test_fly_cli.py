"""``cargo-prm fly --scene``: plans land where asked (``--land-on``), and bad input is refused
before the roadmap is built (issue 13 review)."""

import json

import numpy as np
import pytest
import trimesh

from cargo_prm.roadmap import Roadmap
from tests.cli_helpers import one_line, run

LINK = "tcp:127.0.0.1:5760"


@pytest.fixture
def no_roadmap(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a roadmap was built before the input was checked")

    monkeypatch.setattr(Roadmap, "build", refuse)


def test_a_scene_without_origin_is_refused_before_a_roadmap_is_built(tmp_path, capsys,
                                                                      no_roadmap):
    mesh = trimesh.creation.box(extents=(10.0, 10.0, 20.0))
    mesh.apply_translation((0, 0, 10.0))
    posts = [trimesh.creation.box(extents=(1, 1, 1)) for _ in range(2)]
    posts[0].apply_translation((-50, -50, 0.5))
    posts[1].apply_translation((50, 50, 0.5))
    trimesh.util.concatenate([mesh, *posts]).export(tmp_path / "s.obj")
    (tmp_path / "s.json").write_text(json.dumps({"up": "z"}))
    code, _, err = run(capsys, "fly", "--link", LINK, "--scene", str(tmp_path / "s.obj"),
                       "--start=-40,-40,15", "--goal", "40,40,15")
    assert code == 2
    assert "not geo-referenced" in one_line(err)


def test_land_on_roof_is_checked_before_a_roadmap_is_built(capsys, no_roadmap):
    # (30, 30) in the training block is open ground: there is no roof to land on
    code, _, err = run(capsys, "fly", "--link", LINK, "--scene", "training_block",
                       "--start=-36,-36,15", "--goal", "30,30,25", "--land-on", "roof")
    assert code == 2
    assert "no roof below the goal" in one_line(err)


def test_land_on_is_refused_with_a_mission_file(tmp_path, capsys):
    code, _, err = run(capsys, "fly", "--link", LINK, "--mission", str(tmp_path / "m.plan"),
                       "--land-on", "roof")
    assert code == 2
    assert "--land-on is for planning" in one_line(err)


def test_a_planned_roof_delivery_lands_on_the_roof(monkeypatch):
    from urban.fly_cli import plan_mission
    from urban.world import UrbanWorld

    build = Roadmap.build
    monkeypatch.setattr(Roadmap, "build",  # a small roadmap: this test is about the landing
                        lambda space, planner, n, **kw: build(space, planner, 250, **kw))
    mission = plan_mission("training_block", [-36, -36, 15.0], [-12, -12, 30.0],
                           land_on="roof")
    roof = UrbanWorld.load("training_block").checker.roof_below(np.array([[-12, -12, 30.0]]))
    assert mission.items[-1].kind.value == "land"
    assert mission.items[-1].alt == pytest.approx(roof[0], abs=1e-6)
    assert mission.items[-1].alt > 15.0


def test_fly_with_a_scene_draws_its_buildings_under_the_flown_track(tmp_path, capsys,
                                                                     monkeypatch):
    import cargo_prm.flight as flight
    from cargo_prm.missions import write_mission
    from cargo_prm.missions.model import Home, ItemKind, Mission, MissionItem

    seen = {}

    def fake_fly(url, mission, log_path, plot_path, options=None, buildings=None):
        seen["buildings"] = buildings
        return {"completed": True}

    monkeypatch.setattr(flight, "fly_mission", fake_fly)
    monkeypatch.setattr(flight, "format_summary", lambda summary: "flown")
    home = Home(lat=47.3719620, lon=8.5328163, alt_amsl=408.06)
    mission = Mission(home=home, items=(
        MissionItem(ItemKind.TAKEOFF, home.lat, home.lon, 20.0),
        MissionItem(ItemKind.LAND, home.lat, home.lon, 0.0)))
    write_mission(tmp_path / "m.plan", mission)
    code, _, err = run(capsys, "fly", "--link", LINK, "--mission", str(tmp_path / "m.plan"),
                       "--scene", "downtown", "--log", str(tmp_path / "t.csv"),
                       "--plot", str(tmp_path / "f.png"))
    assert code == 0, err
    tris, heights = seen["buildings"].footprints()
    assert len(tris) > 100 and heights.max() > 20.0  # downtown's towers, around home
