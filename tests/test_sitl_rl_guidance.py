"""The SITL's ``--controller rl``: the swing-free agent flies whole AUTO legs, pass-through at
intermediate waypoints and at rest at the delivery point; ``--controller pd`` unchanged."""

import numpy as np
import pytest

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from cargo_prm.missions.mavlink import mission_to_items
from sitl.autopilot import Autopilot, SitlConfig
from sitl.mission_store import Item
from sitl.rl_guidance import RLGuidance, RLGuidanceConfig, ends_at_rest
from sitl.vehicle import Vehicle
from tests.sitl_helpers import free_port

# take-off column at the first point, two pass-through waypoints, the delivery point (a hold
# over it follows, then the landing); training_block's buildings reach 20 m
ROUTE = np.array([[-36.0, -36.0, 15.0], [-10.0, -6.0, 26.0], [25.0, 23.0, 22.0],
                  [36.0, 36.0, 15.0]])
HOLD_S = 2.0


def _world():
    from urban.collision import AltitudeBand
    from urban.world import UrbanWorld

    return UrbanWorld.load("training_block", AltitudeBand(10.0, 40.0))


def _mission(world):
    from urban.delivery import delivery_mission

    return delivery_mission(world, ROUTE, hold_s=HOLD_S)


def _fly(ap: Autopilot, mission, limit_s: float = 200.0) -> list[dict]:
    """Store ``mission`` on ``ap``, arm, start it in AUTO and fly until landed and disarmed;
    per item completed: its sequence number, the time (s from the start) and the vehicle's
    position (home frame), speed and swing then."""
    ap.store.lists[0] = [Item(d["seq"], d["frame"], d["command"], 0, 1, tuple(d["params"]),
                              d["x"], d["y"], d["z"]) for d in mission_to_items(mission)]
    while ap.now < ap.config.ekf_settle_s + 1.0:
        ap.advance(0.25)
    v = ap.vehicle
    v.armed = True
    ap._set_current(1)
    ap._set_mode(3)  # AUTO
    t0, last, done = ap.now, ap.current, []
    while ap.now - t0 < limit_s and not (v.landed and not v.armed):
        ap.advance(0.02)
        if ap.current != last:
            done.append({"seq": last, "t": ap.now - t0, "pos": v.position,
                         "speed": float(np.linalg.norm(v.velocity)), "swing": v.swing})
            last = ap.current
    return done


def test_at_rest_items_are_the_delivery_point_not_the_waypoints_on_the_way():
    def kinds(cmds, holds, same_pairs):
        same = lambda i, j: (i, j) in same_pairs  # noqa: E731
        return [ends_at_rest(cmds, holds, i, same) if c in (16, 19) else None
                for i, c in enumerate(cmds)][1:]

    # home, take-off, 3 waypoints, a hold over the last one, land
    assert kinds([16, 22, 16, 16, 16, 19, 21], [0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0],
                 {(4, 5)}) == [None, False, False, True, True, None]
    # the same without the hold over it: the waypoint before it stays pass-through
    assert kinds([16, 22, 16, 16, 16, 16, 21], [0.0] * 7, set()) == \
        [None, False, False, False, True, None]
    # a waypoint with a hold time is at rest; a DO_ command between legs is skipped; the
    # last waypoint before an RTL (or the end) is at rest
    assert kinds([16, 22, 16, 178, 16, 16, 20], [0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0], set()) \
        == [None, True, None, False, True, None]
    assert kinds([16, 22, 16, 16], [0.0, 0.0, 0.0, float("nan")], set()) == [None, False, True]


def test_the_goal_shown_is_on_the_leg_at_most_the_lookahead_away():
    g = RLGuidance(agent=None, config=RLGuidanceConfig(exact_leg=15.0, lookahead=6.0),
                   ceiling=100.0)
    a, b = np.array([0.0, 0.0, 20.0]), np.array([100.0, 0.0, 40.0])
    x = np.array([10.0, 5.0, 22.0])  # off the long leg, beside it
    shown = g.shown_goal(x, a, b)
    u = (b - a) / np.linalg.norm(b - a)
    s = float(np.dot(x - a, u))
    assert np.allclose(shown, a + (s + 6.0) * u)
    assert np.allclose(g.shown_goal(np.array([97.0, 0.0, 39.4]), a, b), b)  # near the end
    # on the long leg the ceiling is 2 m above the leg's higher end near the vehicle
    assert g.ceiling_on(x, a, b, shown) == pytest.approx(shown[2] + 2.0)
    short = np.array([12.0, 0.0, 20.0])  # a PRM-RL leg (<= 15 m): the waypoint itself, and
    assert np.allclose(g.shown_goal(a, a, short), short)  # the band's ceiling
    assert g.ceiling_on(a, a, short, short) == 100.0
    # by default every leg the PRM-RL rollouts validate (up to 60 m) is shown its waypoint, as
    # the rollouts flew it; only longer (PRM-SL) legs get the look-ahead goal
    default = RLGuidance(agent=None, config=RLGuidanceConfig(), ceiling=100.0)
    edge = np.array([58.0, 0.0, 25.0])
    assert np.allclose(default.shown_goal(a, a, edge), edge)
    assert not np.allclose(default.shown_goal(a, a, b), b)
    obs = g.observation(np.r_[a, np.zeros(3), 0.0, 0.0, -1.0, np.zeros(6)], b, at_rest=False)
    assert obs.shape == (1, 18) and obs[0, 15] == 1.0  # pass-through; 80 m headroom: capped
    assert obs[0, 16] == 1.0 and obs[0, 17] == 1.0


class _Spy:
    """The agent, recording the arrival kind each observation shows."""

    def __init__(self, agent, ap):
        self.agent, self.ap, self.seen = agent, ap, []

    def act(self, obs):
        self.seen.append((self.ap.current, float(obs[0, 15])))
        return self.agent.act(obs)

    def reset(self):
        self.agent.reset()


def test_rl_guidance_passes_through_waypoints_and_arrives_at_rest_at_the_delivery_point():
    from cargo_prm.torch_policy import single_thread_torch
    from sitl.cli import rl_guidance

    single_thread_torch()
    world = _world()
    mission = _mission(world)
    home = (mission.home.lat, mission.home.lon, mission.home.alt_amsl)
    vehicle = Vehicle()
    vehicle.rl = rl_guidance(world, home, vehicle)
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=home), vehicle,
                   checker=world.checker)
    spy = _Spy(vehicle.rl.agent, ap)
    vehicle.rl.agent = spy
    try:
        done = _fly(ap, mission)
    finally:
        ap.conn.close()
    v = ap.vehicle
    assert [d["seq"] for d in done] == [1, 2, 3, 4, 5, 6], [d["seq"] for d in done]
    assert v.landed and not v.armed and not v.crashed
    assert v.swing_violations == 0 and v.max_swing < np.deg2rad(10.0)
    home_enu = np.array([ROUTE[0, 0], ROUTE[0, 1], 0.0])
    for d in done[1:3]:  # the waypoints on the way: switched inside 1 m, still cruising
        point = ROUTE[d["seq"] - 1] - home_enu
        assert np.linalg.norm(d["pos"] - point) < 1.0
        assert d["speed"] > 0.8, d
    last = done[3]  # the delivery point: at rest (0.5 m, 0.3 m/s, 3 degrees, held 1 s)
    assert np.linalg.norm(last["pos"] - (ROUTE[3] - home_enu)) < 0.5
    assert last["speed"] < 0.3 and last["swing"] < np.deg2rad(3.0)
    assert done[4]["t"] - last["t"] >= HOLD_S + 1.0 - 0.05  # dwell at rest, then the hold
    kinds = {}
    for seq, flag in spy.seen:
        kinds.setdefault(seq, set()).add(flag)
    assert kinds == {2: {1.0}, 3: {1.0}, 4: {0.0}, 5: {0.0}}  # take-off and landing are PD's


def test_pd_guidance_flies_as_before():
    """The PD guidance's flight of the same mission, to the last bit as the code before the
    rl guidance flew it (commit ef13381: item completion times, final state, largest swing)."""
    world = _world()
    mission = _mission(world)
    home = (mission.home.lat, mission.home.lon, mission.home.alt_amsl)
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=home), Vehicle(),
                   checker=world.checker)
    try:
        done = _fly(ap, mission)
    finally:
        ap.conn.close()
    assert [round(d["t"], 3) for d in done] == pytest.approx(
        [8.02, 21.38, 35.96, 43.0, 46.5, 54.26], abs=1e-9)
    assert ap.vehicle.state[0, :3] == pytest.approx([71.99382268, 71.99346929, 0.0], abs=1e-7)
    assert ap.vehicle.max_swing == pytest.approx(0.15415676676406004, abs=1e-12)


def test_alt_band_without_the_rl_guidance_is_refused(capsys):
    from tests.cli_helpers import one_line, run

    code, _, err = run(capsys, "sitl", "--alt-band", "10,40", "--duration", "1")
    assert code == 2 and "--controller rl" in one_line(err)
