"""The urban checker: surface contact, inside buildings, exact sweeps, band and clearance."""

import numpy as np
import pytest

from tests.urban.conftest import box_scene
from urban.collision import AltitudeBand, UrbanChecker
from urban.vehicle import VehicleVolume

BAND = AltitudeBand(2.0, 100.0)


def test_points_inside_a_building_are_occupied_though_fcl_sees_no_contact(city_scene):
    checker = UrbanChecker(city_scene, VehicleVolume(safety_margin=0.0), BAND, fast_path=False)
    deep_inside = np.array([[10.0, 10.0, 12.0]])  # vehicle wholly inside the 20 m building
    assert not checker._poses_hit_fcl(deep_inside)[0]  # FCL alone: no surface contact
    assert checker.inside(deep_inside)[0]
    assert not checker.points_free(deep_inside)[0]
    assert checker.points_free(np.array([[10.0, 10.0, 25.0]]))[0]  # above the roof


def test_fast_path_agrees_with_exact_fcl(city_scene):
    rng = np.random.default_rng(1)
    fast = UrbanChecker(city_scene, band=BAND)
    exact = UrbanChecker(city_scene, band=BAND, fast_path=False)
    pts = fast.space().sample(4000, rng)
    assert np.array_equal(fast.points_free(pts), exact.points_free(pts))
    a = pts[:1500]
    b = a + rng.normal(0, 15, a.shape)
    assert np.array_equal(fast.segments_free(a, b), exact.segments_free(a, b))
    assert exact.fcl_calls > fast.fcl_calls


def test_open3d_distance_agrees_with_fcl_spheres(city_scene):
    checker = UrbanChecker(city_scene, band=BAND)
    import fcl

    rng = np.random.default_rng(2)
    pts = checker.space().sample(3000, rng)
    dist = checker.surface_distance(pts)
    radius = 3.0
    fcl_hit = np.array([checker._collides(fcl.Sphere(radius), np.eye(3), p) for p in pts])
    clear = np.abs(dist - radius) > 1e-3  # away from float32 round-off at the boundary
    assert np.array_equal((dist <= radius)[clear], fcl_hit[clear])


def test_thin_wall_between_free_ends_is_caught_without_gaps(city_scene):
    checker = UrbanChecker(city_scene, VehicleVolume(safety_margin=0.0), BAND)
    a, b = np.array([[30.0, 0.0, 30.0]]), np.array([[50.0, 0.0, 30.0]])  # across the 0.1 m wall
    assert checker.points_free(np.concatenate([a, b])).all()
    assert not checker.segments_free(a, b)[0]
    over = np.array([[30.0, 0.0, 62.5]]), np.array([[50.0, 0.0, 62.5]])
    assert checker.segments_free(*over)[0]


def test_cable_sweep_is_checked_between_quadrotor_and_load():
    # a thin beam across the path at 1 m below the quadrotor: the quadrotor (0.4 m) passes
    # over it and the load (2 m cable) under it; only the swinging-free cable's sheet hits it
    scene = box_scene([(-50, -50, 0, -49, -49, 1), (49, 49, 0, 50, 50, 1),
                       (0, -20, 18.95, 0.1, 20, 19.05)])
    vehicle = VehicleVolume(quad_radius=0.4, cable_length=2.0, cable_radius=0.01,
                            load_radius=0.15, safety_margin=0.0)
    checker = UrbanChecker(scene, vehicle, BAND, fast_path=False)
    a, b = np.array([[-5.0, 0.0, 20.0]]), np.array([[5.0, 0.0, 20.0]])
    assert checker.points_free(np.concatenate([a, b])).all()
    L = vehicle.cable_length * np.array([0, 0, 1.0])
    assert not checker._capsules_hit(a, b, vehicle.r_quad)[0]
    assert not checker._capsules_hit(a - L, b - L, vehicle.r_load)[0]
    assert checker._cable_sheets_hit(a, b)[0]
    assert not checker.segments_free(a, b)[0]


def test_altitude_band_and_ground(city_scene):
    checker = UrbanChecker(city_scene, VehicleVolume(), AltitudeBand(10.0, 50.0))
    pts = np.array([[-50.0, -50.0, 5.0], [-50.0, -50.0, 30.0], [-50.0, -50.0, 51.0]])
    assert checker.points_free(pts).tolist() == [False, True, False]
    low = UrbanChecker(city_scene, VehicleVolume(cable_length=3.0), AltitudeBand(0.0, 50.0))
    assert not low.points_free(np.array([[-50.0, -50.0, 2.0]]))[0]  # the load would be buried
    a, b = np.array([[-50.0, -50.0, 30.0]]), np.array([[-50.0, -40.0, 60.0]])
    assert not checker.segments_free(a, b)[0]


def test_clearance_is_signed_distance_to_buildings_and_ground(city_scene):
    checker = UrbanChecker(city_scene, band=BAND)
    pts = np.array([[25.0, 10.0, 10.0], [10.0, 10.0, 15.0], [-80.0, -80.0, 4.0]])
    c = checker.clearance(pts)
    assert c[0] == pytest.approx(5.0, abs=1e-3)  # 5 m east of the 20 m building
    assert c[1] == pytest.approx(-5.0, abs=1e-3)  # inside, 5 m from the roof
    assert c[2] == pytest.approx(4.0, abs=1e-3)  # the ground is nearest


def test_batches_equal_one_at_a_time(city_scene):
    checker = UrbanChecker(city_scene, band=BAND)
    rng = np.random.default_rng(4)
    pts = checker.space().sample(200, rng)
    one = np.array([checker.points_free(p[None])[0] for p in pts])
    assert np.array_equal(one, checker.points_free(pts))


@pytest.mark.parametrize("fast_path", [True, False])
def test_moves_between_free_nodes_skip_the_end_checks_with_the_same_verdicts(city_scene,
                                                                            fast_path):
    checker = UrbanChecker(city_scene, band=BAND, fast_path=fast_path)
    rng = np.random.default_rng(3)
    pts = checker.space().sample(3000, rng)
    free = pts[checker.points_free(pts)]
    a, b = free[: len(free) // 2], free[len(free) // 2: 2 * (len(free) // 2)]
    c0 = checker.fcl_calls
    full = checker.segments_free(a, b)
    c1 = checker.fcl_calls
    assert 0 < full.sum() < len(full)  # both kinds of verdict occur
    assert np.array_equal(checker.segments_free_from_free(a, b), full)
    saved = (c1 - c0) - (checker.fcl_calls - c1)
    assert saved > 0 if not fast_path else saved >= 0  # the end poses are not queried again


def test_the_fingerprint_changes_with_the_inside_test_version(city_scene, monkeypatch):
    # roadmaps are trusted only for the checker that built them: a changed inside test
    # (issue 13 review: orientation per closed shell) must not reuse older roadmap files
    import urban.inside

    before = UrbanChecker(city_scene).fingerprint()
    assert UrbanChecker(city_scene).fingerprint() == before
    monkeypatch.setattr(urban.inside, "VERSION", urban.inside.VERSION + "-next")
    assert UrbanChecker(city_scene).fingerprint() != before
