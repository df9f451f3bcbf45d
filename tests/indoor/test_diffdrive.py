"""Unicycle kinematics, the analytic-room LIDAR test and exact disc-versus-cell contact."""

import numpy as np
import pytest

from cargo_prm.errors import InputError
from indoor.diffdrive import (
    DiffDriveParams,
    LidarConfig,
    arc_sagitta,
    command_from_action,
    unicycle_step,
)
from indoor.nav_sim import DiffDriveSim
from indoor.occupancy import OccupancyMap


def test_straight_and_arc_motion_match_closed_form():
    pose = np.array([[1.0, 2.0, 0.5], [0.0, 0.0, 0.0]])
    v, w = np.array([0.3, 0.3]), np.array([0.0, 0.5])
    out = unicycle_step(pose, v, w, 2.0)
    assert np.allclose(out[0], [1 + 0.6 * np.cos(0.5), 2 + 0.6 * np.sin(0.5), 0.5])
    radius = 0.3 / 0.5  # arc of radius v / omega about (0, R)
    assert np.allclose(out[1], [radius * np.sin(1.0), radius * (1 - np.cos(1.0)), 1.0])


def test_many_small_steps_equal_one_big_step_on_an_arc():
    pose = np.array([[0.0, 0.0, 1.0]])
    v, w = np.array([0.25]), np.array([-0.4])
    small = pose
    for _ in range(100):
        small = unicycle_step(small, v, w, 0.01)
    assert np.allclose(small, unicycle_step(pose, v, w, 1.0), atol=1e-12)


def test_actions_map_to_the_seed_limits_and_heading_wraps():
    p = DiffDriveParams()
    v, w = command_from_action(np.array([[-1.0, -1.0], [1.0, 1.0], [3.0, 0.0]]), p)
    assert np.allclose(v, [0.0, 0.3, 0.3]) and np.allclose(w, [-0.5, 0.5, 0.0])
    out = unicycle_step(np.array([[0.0, 0.0, 3.1]]), np.array([0.0]), np.array([0.5]), 1.0)
    assert -np.pi <= out[0, 2] < np.pi and np.isclose(out[0, 2], 3.6 - 2 * np.pi)


def test_sagitta_bounds_the_arc_from_its_chord():
    v, w, dt = np.array([0.3]), np.array([0.5]), 0.1
    s = arc_sagitta(v, w, dt)[0]
    end = unicycle_step(np.zeros((1, 3)), v, w, dt)[0, :2]
    ts = np.linspace(0, dt, 201)
    arc = np.stack([unicycle_step(np.zeros((1, 3)), v, w, t)[0, :2] for t in ts])
    chord_dist = np.abs(end[0] * arc[:, 1] - end[1] * arc[:, 0]) / np.linalg.norm(end)
    assert np.isclose(chord_dist.max(), s, rtol=1e-3)


def test_bad_robot_numbers_are_input_errors():
    with pytest.raises(InputError):
        DiffDriveParams(v_max=0)
    with pytest.raises(InputError):
        DiffDriveParams(dt=float("nan"))
    with pytest.raises(InputError):
        LidarConfig.preset("nope")


def _room(res=0.1):
    """A 10 m x 8 m room: interior [0, 10] x [0, 8], one-cell walls outside it."""
    rows, cols = int(round(8 / res)) + 2, int(round(10 / res)) + 2
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyMap(occ, res, (-res, -res))


def _analytic_ranges(x, y, angles, max_range):
    out = []
    for a in angles:
        c, s = np.cos(a), np.sin(a)
        hits = [t for t, ok in (((10 - x) / c if c > 1e-12 else 0, c > 1e-12),
                                ((0 - x) / c if c < -1e-12 else 0, c < -1e-12),
                                ((8 - y) / s if s > 1e-12 else 0, s > 1e-12),
                                ((0 - y) / s if s < -1e-12 else 0, s < -1e-12)) if ok]
        out.append(min(min(hits), max_range))
    return np.array(out)


@pytest.mark.parametrize("preset", ["seed7", "prm_rl64"])
def test_lidar_matches_distances_to_the_walls_of_an_analytic_room(preset):
    lidar = LidarConfig.preset(preset)
    sim = DiffDriveSim([_room()], 1, lidar=lidar)
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(0.5, 9.5, 40), rng.uniform(0.5, 7.5, 40),
                             rng.uniform(-np.pi, np.pi, 40)])
    got = sim.scan(poses, map_idx=np.zeros(40, dtype=np.int64))
    want = np.stack([_analytic_ranges(x, y, th + np.asarray(lidar.angles), lidar.max_range)
                     for x, y, th in poses])
    assert got.shape == (40, lidar.n_beams)
    assert np.abs(got - want).max() < 1e-9
    assert np.any(got == lidar.max_range)  # some beams see nothing within 9 m


def test_lidar_range_noise_has_the_configured_spread():
    sim = DiffDriveSim([_room()], 2000, lidar=LidarConfig(noise=0.05))
    starts = np.tile([[5.0, 4.0]], (2000, 1))
    obs = sim.reset(starts, starts + 1, np.random.default_rng(0), headings=np.zeros(2000))
    ranges = obs[:, 5:] * sim.lidar.max_range
    clean = sim.scan()
    assert abs(np.std(ranges[:, 3] - clean[:, 3]) - 0.05) < 0.005  # beam 3 points at x = 10


def _brute_capsule_hits(occ, res, p0, p1, r):
    """Dense sampling of the segment with the exact point-to-square distance (reference)."""
    ts = np.linspace(0, 1, 4001)[:, None]
    pts = p0 + ts * (p1 - p0)
    best = np.inf
    for iy, ix in np.argwhere(occ):
        x0, y0 = ix * res, iy * res
        dx = np.maximum(np.maximum(x0 - pts[:, 0], 0), pts[:, 0] - (x0 + res))
        dy = np.maximum(np.maximum(y0 - pts[:, 1], 0), pts[:, 1] - (y0 + res))
        best = min(best, np.sqrt(dx * dx + dy * dy).min())
    return best


def test_disc_contact_is_exact_against_cells():
    occ = np.zeros((12, 12), dtype=bool)
    occ[5, 5] = occ[5, 6] = occ[8, 2] = True
    grid = OccupancyMap(occ, 0.5, (0.0, 0.0))
    sim = DiffDriveSim([grid], 1, robot=DiffDriveParams(radius=0.3))
    rng = np.random.default_rng(1)
    p0 = rng.uniform(0.5, 5.5, (300, 2))
    p1 = p0 + rng.normal(0, 0.6, (300, 2))
    p1 = np.clip(p1, 0.4, 5.6)
    hit = sim.collides(p0, p1, map_idx=np.zeros(300, dtype=np.int64))
    dist = np.array([_brute_capsule_hits(occ, 0.5, a, b, 0.3) for a, b in zip(p0, p1, strict=True)])
    clear = np.abs(dist - 0.3) > 2e-3  # sampling resolves the distance to ~1e-3 m
    assert np.array_equal(hit[clear], dist[clear] <= 0.3)
    assert hit.any() and (~hit).any()


def test_touching_by_a_hair_is_contact_and_leaving_the_map_is_too():
    occ = np.zeros((10, 10), dtype=bool)
    occ[4, 6] = True  # square [6, 7] x [4, 5] at 1 m cells
    sim = DiffDriveSim([OccupancyMap(occ)], 3, robot=DiffDriveParams(radius=0.5))
    p = np.array([[5.5, 4.5], [5.49, 4.5], [0.4, 5.0]])
    hit = sim.collides(p, p, map_idx=np.zeros(3, dtype=np.int64))
    assert hit.tolist() == [True, False, True]
