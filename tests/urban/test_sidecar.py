"""Sidecars are validated (issue 13, failure 1) and projected CRSs place scenes exactly
(failure 2)."""

import json

import numpy as np
import pytest
import trimesh

from cargo_prm import InputError
from cargo_prm.missions import mission_from_enu_path
from urban.scene import load_scene

HELSINKI = {"lat": 60.17, "lon": 24.94, "alt": 12.0}  # 2 degrees west of UTM 35's meridian


def _scene_file(tmp_path, sidecar: dict | None, vertices_offset=(0.0, 0.0), name="city",
                suffix=".ply"):
    parts = []
    for x, y in ((-1000, -1000), (1000, -1000), (-1000, 1000), (1000, 1000), (0, 0)):
        m = trimesh.creation.box(extents=(4.0, 4.0, 10.0))
        m.apply_translation((x + vertices_offset[0], y + vertices_offset[1], 5.0))
        parts.append(m)
    path = tmp_path / f"{name}{suffix}"
    trimesh.util.concatenate(parts).export(path)
    if sidecar is not None:
        (tmp_path / f"{name}.json").write_text(json.dumps(sidecar))
    return path


@pytest.mark.parametrize("sidecar,message", [
    ({"up": "z", "origin": {"latitude": 60.0, "longitude": 25.0, "altitude": 10.0}},
     r"unknown key 'origin\.altitude'.*origin\.lat"),
    ({"up": "z", "origin": {"lat": 60.0, "lon": 25.0}}, r"origin\.alt is missing"),
    ({"up": "z", "origin": {"lat": "60", "lon": 25.0, "alt": 0}}, r"origin\.lat must be a number"),
    ({"up": "z", "origin": [60.0, 25.0, 0.0]}, "origin must be a table"),
    ({"up": "z", "orign": {"lat": 60.0, "lon": 25.0, "alt": 0}},
     r"unknown key 'orign'; accepted keys: up, origin, crs"),
    ({"origin": HELSINKI}, "'up' is required"),
    ({"up": "x", "origin": HELSINKI}, "up must be"),
    ({"up": "z", "scale": "1"}, "scale must be a number"),
    ({"up": "z", "scale": True}, "scale must be a number"),
    ({"up": "z", "extent": [[0, 0], [1]]}, r"extent must be \[\[xmin"),
    ({"up": "z", "default_start": [1, 2]}, r"default_start must be \[x, y, z\]"),
    ({"up": "z", "crs": "EPSG:32635"}, "crs needs an origin"),
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:99999999"}, "not a coordinate reference"),
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:4326"}, "not a projected CRS"),
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:2277"}, "only metre grids"),  # US feet
    ({"up": "z", "origin": HELSINKI, "crs_offset": [1, 2]}, "crs_offset needs crs"),
    # web Mercator metres are half a ground metre at Helsinki: clearances would be doubled
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:3857"}, r"scale factor of 2\.0103"),
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:3395"}, r"scale factor of 2\.005"),
    # a UTM zone far from the scene: outside its area of use (and 0.9 % off in scale)
    ({"up": "z", "origin": HELSINKI, "crs": "EPSG:32632"}, r"made for Between 6°E and 12°E"),
    (None, "has no sidecar"),
])
def test_bad_sidecars_are_one_line_errors_naming_the_key(tmp_path, sidecar, message):
    path = _scene_file(tmp_path, sidecar)
    with pytest.raises(InputError, match=message) as info:
        load_scene(path)
    assert "\n" not in str(info.value)


def test_a_scene_without_origin_plans_but_refuses_geo_use(tmp_path):
    scene = load_scene(_scene_file(tmp_path, {"up": "z"}))
    assert not scene.georeferenced
    with pytest.raises(InputError, match="not geo-referenced"):
        scene.geo_frame()


def test_up_axis_is_taken_from_the_sidecar_never_guessed(tmp_path):
    # the same z-up mesh, stored as .glb (whose format says Y-up): the sidecar decides
    mesh = trimesh.creation.box(extents=(100.0, 50.0, 10.0))
    mesh.apply_translation((0, 0, 5.0))
    mesh.export(tmp_path / "flat.glb")
    (tmp_path / "flat.json").write_text(json.dumps({"up": "z"}))
    scene = load_scene(tmp_path / "flat.glb")
    assert np.allclose(np.ptp(scene.bounds, axis=0), [100, 50, 10])


def _utm35():
    from pyproj import Transformer

    return (Transformer.from_crs("EPSG:4326", "EPSG:32635", always_xy=True),
            Transformer.from_crs("EPSG:32635", "EPSG:4326", always_xy=True))


def _metres_between(lat_a, lon_a, lat_b, lon_b):
    from pyproj import Geod

    _, _, dist = Geod(ellps="WGS84").inv(lon_a, lat_a, lon_b, lat_b)
    return np.abs(dist)


@pytest.mark.parametrize("absolute", [False, True])
def test_projected_scene_missions_match_pyproj_to_a_centimetre(tmp_path, absolute):
    forward, inverse = _utm35()
    e0, n0 = forward.transform(HELSINKI["lon"], HELSINKI["lat"])
    sidecar = {"up": "z", "origin": HELSINKI, "crs": "EPSG:32635"}
    if absolute:  # the mesh in absolute UTM metres, as GIS tools export it
        sidecar["crs_offset"] = [0.0, 0.0]
    # absolute grid metres need float64 vertices: OBJ text, not PLY's float32
    path = _scene_file(tmp_path, sidecar, (e0, n0) if absolute else (0.0, 0.0),
                       suffix=".obj" if absolute else ".ply")
    scene = load_scene(path)
    assert np.allclose(scene.bounds[:, :2], [[-1002, -1002], [1002, 1002]], atol=1e-6)
    corners = np.array([[-1000, -1000, 30], [1000, -1000, 40], [1000, 1000, 50],
                        [-1000, 1000, 60], [0, 0, 70]], float)
    mission = mission_from_enu_path(corners, scene.origin, scene.ground_z,
                                    frame=scene.geo_frame())
    want_lon, want_lat = inverse.transform(corners[:, 0] + e0, corners[:, 1] + n0)
    got = mission.positions()[:5]
    assert np.all(_metres_between(got[:, 0], got[:, 1], want_lat, want_lon) < 0.01)
    assert mission.home.alt_amsl == pytest.approx(HELSINKI["alt"])
    assert np.allclose(got[:, 2], corners[:, 2], atol=1e-9)  # heights above home
    # round trip through the frame, as --start-geo uses it
    back = scene.geo_frame().from_geodetic(want_lat, want_lon, HELSINKI["alt"] + corners[:, 2])
    assert np.allclose(back, corners, atol=0.01)
    # what treating UTM metres as local ENU did: tens of metres off at the corners
    enu = mission_from_enu_path(corners, scene.origin, scene.ground_z).positions()[:5]
    assert _metres_between(enu[:, 0], enu[:, 1], want_lat, want_lon).max() > 20.0


def test_toml_sidecar_with_crs_and_epsg_integer(tmp_path):
    path = _scene_file(tmp_path, None)
    (tmp_path / "city.toml").write_text('up = "z"\ncrs = 32635\n[origin]\nlat = 60.17\n'
                                        'lon = 24.94\nalt = 12.0\n')
    scene = load_scene(path)
    assert scene.crs == "EPSG:32635" and scene.georeferenced


def test_a_crs_off_scale_at_the_far_side_of_the_scene_is_refused(tmp_path):
    # a transverse Mercator on the origin's meridian (a PROJ string: no area of use) is exact
    # at the origin but 0.9 % off 750 km east of it: the scene's extent decides
    crs = "+proj=tmerc +lat_0=60.17 +lon_0=24.94 +k=1 +x_0=0 +y_0=0 +ellps=GRS80 +units=m"
    sidecar = {"up": "z", "origin": HELSINKI, "crs": crs}
    assert load_scene(_scene_file(tmp_path, sidecar)).crs == crs  # a 2 km scene is fine
    path = _scene_file(tmp_path, sidecar, vertices_offset=(750_000.0, 0.0), name="wide")
    with pytest.raises(InputError, match=r"scale factor of 1\.00[6-9]\d* over scene .*wide"):
        load_scene(path)
