"""Mission model, ENU <-> WGS84, and every file format: round trips and bad files."""

import json

import numpy as np
import pytest

from cargo_prm import InputError
from cargo_prm.missions import (
    Home,
    ItemKind,
    Mission,
    MissionItem,
    mission_from_enu_path,
    read_mission,
    write_mission,
)

ORIGIN = (47.3779, 8.5403, 408.0)  # Zurich
FORMATS = [".plan", ".waypoints", ".kml", ".geojson"]


@pytest.fixture
def mission():
    path = np.array([[0.0, 0.0, 30.0], [120.0, 40.0, 45.0], [300.0, -80.5, 60.25],
                     [512.3, 10.0, 40.0]])
    return mission_from_enu_path(path, ORIGIN, ground_z=0.0, hold_s=12.5, finish="land")


def test_mission_from_path_has_takeoff_waypoints_hold_land(mission):
    kinds = [it.kind for it in mission.items]
    assert kinds == [ItemKind.TAKEOFF, ItemKind.WAYPOINT, ItemKind.WAYPOINT, ItemKind.WAYPOINT,
                     ItemKind.HOLD, ItemKind.LAND]
    assert mission.items[0].alt == pytest.approx(30.0, abs=1e-6)
    assert mission.items[4].hold_s == 12.5
    # ENU positions come back (relative to home on the ground under the start)
    enu = mission.to_enu(ORIGIN)
    assert np.allclose(enu[1:4], [[120.0, 40.0, 45.0], [300.0, -80.5, 60.25],
                                  [512.3, 10.0, 40.0]], atol=1e-3)
    assert mission.home.alt_amsl == pytest.approx(408.0, abs=1e-6)


@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip_within_1e7_degrees_and_1_cm(tmp_path, mission, suffix):
    target = tmp_path / f"m{suffix}"
    write_mission(target, mission)
    back = read_mission(target)
    assert back.close_to(mission, deg=1e-7, metres=0.01)


@pytest.mark.parametrize("src", FORMATS)
@pytest.mark.parametrize("dst", FORMATS)
def test_convert_between_any_two_formats(tmp_path, mission, src, dst):
    a, b = tmp_path / f"a{src}", tmp_path / f"b{dst}"
    write_mission(a, mission)
    write_mission(b, read_mission(a))
    assert read_mission(b).close_to(mission)


def test_rtl_finish_round_trips(tmp_path):
    m = mission_from_enu_path(np.array([[0, 0, 20.0], [50, 0, 20.0]]), ORIGIN, finish="rtl")
    assert m.items[-1].kind is ItemKind.RTL
    for suffix in FORMATS:
        write_mission(tmp_path / f"r{suffix}", m)
        assert read_mission(tmp_path / f"r{suffix}").close_to(m)


def test_plan_is_shaped_like_qgroundcontrols(tmp_path, mission):
    write_mission(tmp_path / "m.plan", mission)
    doc = json.loads((tmp_path / "m.plan").read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["groundStation"] == "QGroundControl"
    assert set(doc) >= {"geoFence", "rallyPoints", "mission"}
    m = doc["mission"]
    assert m["plannedHomePosition"] == [mission.home.lat, mission.home.lon,
                                        mission.home.alt_amsl]
    first = m["items"][0]
    assert set(first) == {"AMSLAltAboveTerrain", "Altitude", "AltitudeMode", "autoContinue",
                          "command", "doJumpId", "frame", "params", "type"}
    assert first["type"] == "SimpleItem" and first["command"] == 22 and first["frame"] == 3
    assert first["params"][3] is None and len(first["params"]) == 7
    assert [it["doJumpId"] for it in m["items"]] == list(range(1, len(m["items"]) + 1))


def test_wpl_loads_in_pymavlink(tmp_path, mission):
    from pymavlink import mavwp

    target = tmp_path / "m.waypoints"
    write_mission(target, mission)
    assert target.read_text().splitlines()[0] == "QGC WPL 110"
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(target))
    assert count == len(mission.items) + 1  # row 0 is home
    home = loader.wp(0)
    assert home.frame == 0 and home.x == pytest.approx(mission.home.lat, abs=1e-7)
    for i, item in enumerate(mission.items, start=1):
        wp = loader.wp(i)
        assert wp.command == item.kind.command and wp.frame == 3
        assert wp.x == pytest.approx(item.lat, abs=1e-7)
        assert wp.y == pytest.approx(item.lon, abs=1e-7)
        assert wp.z == pytest.approx(item.alt, abs=1e-3)


def test_geojson_heights_are_ellipsoidal_as_rfc7946_says(tmp_path, mission):
    from cargo_prm.missions.heights import default_geoid

    geoid = default_geoid()
    if geoid is None:
        pytest.skip("no EGM96 grid installed (Debian proj-data); make setup installs it")
    write_mission(tmp_path / "m.geojson", mission)
    doc = json.loads((tmp_path / "m.geojson").read_text())
    assert doc["heights"]["coordinates"] == "ellipsoidal" and "EGM96" in doc["heights"]["geoid"]
    route = next(f for f in doc["features"] if f["properties"]["role"] == "route")
    lon, lat, h = route["geometry"]["coordinates"][1]
    assert (lat, lon) == (mission.items[1].lat, mission.items[1].lon)
    amsl = mission.home.alt_amsl + mission.items[1].alt
    # EGM96 puts the geoid 47-48 m above the ellipsoid around Zurich (NGA's EGM96 tables)
    assert 46.5 < h - amsl < 48.5
    from pyproj import Transformer

    shift = Transformer.from_pipeline(f"+proj=vgridshift +grids={geoid.grid} +multiplier=1")
    assert h == pytest.approx(shift.transform(lon, lat, amsl)[2], abs=1e-6)
    # the reader takes the altitudes from the properties: the round trip is exact
    assert read_mission(tmp_path / "m.geojson").close_to(mission)


def test_geojson_without_a_geoid_grid_says_its_heights_are_amsl(tmp_path, mission,
                                                                 monkeypatch):
    from cargo_prm.missions import heights

    monkeypatch.setattr(heights, "default_geoid", lambda: None)
    write_mission(tmp_path / "m.geojson", mission)
    doc = json.loads((tmp_path / "m.geojson").read_text())
    assert doc["heights"]["coordinates"] == "amsl" and "not the WGS 84" in doc["heights"]["note"]
    route = next(f for f in doc["features"] if f["properties"]["role"] == "route")
    assert route["geometry"]["coordinates"][1][2] == pytest.approx(
        mission.home.alt_amsl + mission.items[1].alt)
    assert read_mission(tmp_path / "m.geojson").close_to(mission)


def test_kml_route_is_relative_to_ground(tmp_path, mission):
    write_mission(tmp_path / "m.kml", mission)
    text = (tmp_path / "m.kml").read_text()
    assert "<LineString>" in text and "<altitudeMode>relativeToGround</altitudeMode>" in text


@pytest.mark.parametrize("suffix", FORMATS)
def test_truncated_or_corrupt_files_are_one_line_errors(tmp_path, mission, suffix):
    good = tmp_path / f"good{suffix}"
    write_mission(good, mission)
    data = good.read_text()
    bad = tmp_path / f"bad{suffix}"
    bad.write_text(data[: len(data) // 2])
    with pytest.raises(InputError) as info:
        read_mission(bad)
    assert "\n" not in str(info.value)
    bad.write_text("\x00garbage")
    with pytest.raises(InputError):
        read_mission(bad)


def test_unknown_extension_and_missing_file(tmp_path, mission):
    with pytest.raises(InputError, match="unknown extension"):
        write_mission(tmp_path / "m.docx", mission)
    with pytest.raises(InputError, match="does not exist"):
        read_mission(tmp_path / "gone.plan")


def test_failed_write_keeps_the_old_file(tmp_path, mission, monkeypatch):
    target = tmp_path / "m.plan"
    write_mission(target, mission)
    before = target.read_text()
    import cargo_prm.missions.qgc_plan as qgc

    monkeypatch.setattr(qgc, "to_plan_dict", lambda m: {"x": object()})  # not serialisable
    with pytest.raises(TypeError):
        write_mission(target, mission)
    assert target.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.plan"]


def test_invalid_items_are_refused():
    with pytest.raises(InputError):
        MissionItem(ItemKind.WAYPOINT, 91.0, 0.0, 10.0)
    with pytest.raises(InputError):
        MissionItem(ItemKind.WAYPOINT, 0.0, 0.0, float("nan"))
    with pytest.raises(InputError):
        Mission(Home(0.0, 0.0, 0.0), ())


def _without_home_amsl(path):
    doc = json.loads(path.read_text())
    home = next(f for f in doc["features"] if f["properties"]["role"] == "home")
    del home["properties"]["alt_amsl_m"]
    path.write_text(json.dumps(doc))


def test_geojson_home_without_amsl_is_read_through_the_geoid(tmp_path, mission):
    # an RFC 7946 home carries only its ellipsoidal height: converted back through the geoid
    from cargo_prm.missions.heights import default_geoid

    if default_geoid() is None:
        pytest.skip("no EGM96 grid installed (Debian proj-data); make setup installs it")
    write_mission(tmp_path / "m.geojson", mission)
    _without_home_amsl(tmp_path / "m.geojson")
    back = read_mission(tmp_path / "m.geojson")
    assert back.home.alt_amsl == pytest.approx(mission.home.alt_amsl, abs=1e-6)


def test_geojson_home_without_amsl_and_without_a_geoid_is_one_line(tmp_path, mission,
                                                                   monkeypatch):
    from cargo_prm.missions import heights

    write_mission(tmp_path / "m.geojson", mission)
    _without_home_amsl(tmp_path / "m.geojson")
    doc = json.loads((tmp_path / "m.geojson").read_text())
    doc["heights"]["coordinates"] = "ellipsoidal"
    (tmp_path / "m.geojson").write_text(json.dumps(doc))
    monkeypatch.setattr(heights, "default_geoid", lambda: None)
    with pytest.raises(InputError, match="no EGM96 geoid grid is installed") as info:
        read_mission(tmp_path / "m.geojson")
    assert str(info.value).startswith(str(tmp_path / "m.geojson"))


def test_a_bad_geojson_fence_error_names_the_file(tmp_path, mission):
    from dataclasses import replace

    from cargo_prm.missions import Geofence

    square = ((47.37, 8.53), (47.37, 8.55), (47.38, 8.55), (47.38, 8.53))
    write_mission(tmp_path / "m.geojson", replace(mission, fence=Geofence((square,), 10, 60)))
    doc = json.loads((tmp_path / "m.geojson").read_text())
    fence = next(f for f in doc["features"] if f["properties"]["role"] == "geofence")
    fence["geometry"]["coordinates"][0] = fence["geometry"]["coordinates"][0][:2] + [
        fence["geometry"]["coordinates"][0][0]]
    (tmp_path / "m.geojson").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="three vertices") as info:
        read_mission(tmp_path / "m.geojson")
    assert str(info.value).startswith(str(tmp_path / "m.geojson"))
