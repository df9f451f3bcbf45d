"""Geofences: the .plan's geoFence as QGroundControl writes it, and the MAVLink fence items."""

import json

import numpy as np
import pytest

from cargo_prm import InputError
from cargo_prm.missions import Geofence, mission_from_enu_path, read_mission, write_mission
from cargo_prm.missions.fence_items import fence_to_items, items_to_fence

ORIGIN = (47.3769, 8.5417, 408.0)
SQUARE = ((47.37, 8.53), (47.37, 8.55), (47.38, 8.55), (47.38, 8.53))


def _mission(fence):
    path = np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 30.0]])
    return mission_from_enu_path(path, ORIGIN, fence=fence)


def test_plan_geofence_is_written_as_qgroundcontrol_writes_it_and_read_back(tmp_path):
    mission = _mission(Geofence((SQUARE,), 10.0, 120.0))
    write_mission(tmp_path / "m.plan", mission)
    fence = json.loads((tmp_path / "m.plan").read_text())["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    (poly,) = fence["polygons"]
    assert poly == {"inclusion": True, "polygon": [list(v) for v in SQUARE], "version": 1}
    assert fence["cargo_prm_altitude_band_m"] == [10.0, 120.0]
    back = read_mission(tmp_path / "m.plan")
    assert back.fence == mission.fence


def test_geojson_carries_the_geofence_as_a_polygon(tmp_path):
    mission = _mission(Geofence((SQUARE,), 10.0, 120.0))
    write_mission(tmp_path / "m.geojson", mission)
    doc = json.loads((tmp_path / "m.geojson").read_text())
    (fence,) = [f for f in doc["features"] if f["properties"]["role"] == "geofence"]
    ring = fence["geometry"]["coordinates"][0]
    assert fence["geometry"]["type"] == "Polygon" and ring[0] == ring[-1] and len(ring) == 5
    assert ring[0] == [SQUARE[0][1], SQUARE[0][0]]  # [lon, lat]
    assert read_mission(tmp_path / "m.geojson").fence == mission.fence


def test_plan_without_fence_keeps_the_empty_geofence(tmp_path):
    write_mission(tmp_path / "m.plan", _mission(None))
    fence = json.loads((tmp_path / "m.plan").read_text())["geoFence"]
    assert fence == {"circles": [], "polygons": [], "version": 2}
    assert read_mission(tmp_path / "m.plan").fence is None


def test_fence_items_round_trip_and_count_vertices():
    fence = Geofence((SQUARE, SQUARE[:3]), 10.0, 50.0)
    items = fence_to_items(fence)
    assert [it["command"] for it in items] == [5001] * 7
    assert [it["params"][0] for it in items] == [4.0] * 4 + [3.0] * 3
    assert [it["seq"] for it in items] == list(range(7))
    assert items_to_fence(items).polygons == fence.polygons
    with pytest.raises(InputError, match="does not fit"):
        items_to_fence(items[:5])


def test_bad_fences_are_refused():
    with pytest.raises(InputError, match="three vertices"):
        Geofence((SQUARE[:2],))
    with pytest.raises(InputError, match="MIN < MAX"):
        Geofence((SQUARE,), 50.0, 10.0)


def test_mission_info_shows_the_fence(tmp_path, capsys):
    from tests.cli_helpers import run

    write_mission(tmp_path / "m.plan", _mission(Geofence((SQUARE,), 10.0, 120.0)))
    code, out, _ = run(capsys, "mission", "info", str(tmp_path / "m.plan"))
    assert code == 0 and "fence     1 inclusion polygon(s) of 4 vertices, 10 to 120 m" in out


@pytest.mark.parametrize("fence,key", [
    ("square", "geoFence must be an object"),
    ({"version": 2, "polygons": "abc"}, "geoFence.polygons must be a list"),
    ({"version": 2, "polygons": ["abc"]}, r"geoFence.polygons\[0\] must be an object"),
    ({"version": 2, "polygons": [{"inclusion": True, "polygon": 5}]},
     r"geoFence.polygons\[0\].polygon must be a list of \[lat, lon\]"),
    ({"version": 2, "polygons": [{"inclusion": True, "polygon": [[47.0, "x"]]}]},
     r"geoFence.polygons\[0\].polygon must be a list"),
    ({"version": 2, "polygons": [{"inclusion": True, "polygon": [[47.0, 8.0], [47.1, 8.0]]}]},
     "geoFence: a geofence polygon needs at least three vertices"),
    ({"version": 2, "circles": {"r": 5}}, "geoFence.circles must be a list"),
    ({"version": 2, "polygons": [{"inclusion": True, "polygon": [list(v) for v in SQUARE]}],
      "cargo_prm_altitude_band_m": [10]}, "cargo_prm_altitude_band_m must be"),
])
def test_a_malformed_plan_geofence_is_bad_input_naming_the_file_and_key(tmp_path, capsys,
                                                                        fence, key):
    from tests.cli_helpers import one_line, run

    write_mission(tmp_path / "m.plan", _mission(None))
    doc = json.loads((tmp_path / "m.plan").read_text())
    doc["geoFence"] = fence
    (tmp_path / "m.plan").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=key) as info:
        read_mission(tmp_path / "m.plan")
    assert str(info.value).startswith(str(tmp_path / "m.plan"))
    code, _, err = run(capsys, "mission", "info", str(tmp_path / "m.plan"))
    assert code == 2 and "m.plan" in one_line(err)
