"""A PRM-RL start or goal needs the agent's at-rest tolerance of room beyond the vehicle's
safety volume (urban.end_room)."""

import numpy as np
import pytest

from cargo_prm.errors import InputError
from tests.cli_helpers import one_line, run
from tests.urban.test_prm_rl_cli import small_scene  # noqa: F401 (fixture)
from urban.end_room import END_ROOM, check_end_room, ends_have_room


def test_room_is_measured_beyond_the_vehicle_s_safety_volume(world):
    r = world.checker.vehicle.r_quad  # quadrotor radius plus the 0.5 m safety margin
    # beside the 30 m building's east face (x = 20), at mid height, and in the open
    xs = 20.0 + r + np.array([0.2, 0.45, 0.55, 0.9])
    points = np.stack([xs, np.full(4, 10.0), np.full(4, 20.0)], axis=1)
    assert world.checker.points_free(points).all()  # all free for the vehicle itself
    assert ends_have_room(world.checker, points).tolist() == [False, False, True, True]
    assert ends_have_room(world.checker, points, room=0.1).all()
    assert END_ROOM == 0.5
    # the load hangs 0.8 m below: over a roof edge the load's sphere decides
    over_roof = np.array([[10.0, 10.0, 30.0 + 0.8 + world.checker.vehicle.r_load + 0.3]])
    assert world.checker.points_free(over_roof).all()
    assert not ends_have_room(world.checker, over_roof)[0]
    with pytest.raises(InputError, match=r"goal \(21\.1, 10\.0, 20\.0\) is closer than 0\.5 m"
                       r".*farther from the wall"):
        check_end_room(world.checker, points[0], "goal")
    check_end_room(world.checker, points[3], "start")  # room: no error


def test_rl_plan_refuses_an_end_without_room(small_scene, tmp_path, capsys,  # noqa: F811
                                             monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "urban", "plan", "--scene", str(small_scene), "--nodes", "10",
                       "--alt-band", "10,30", "--local-planner", "rl", "--start", "4.1,0,20",
                       "--goal", "15,15,20", "--out", "m.plan")
    assert code == 2, err
    assert "start (4.1, 0.0, 20.0) is closer than 0.5 m" in one_line(err)
    assert not list(tmp_path.iterdir())
