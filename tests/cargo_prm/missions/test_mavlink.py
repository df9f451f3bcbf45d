"""The wire form's verification rules: what a vehicle may change when it stores a mission."""

from cargo_prm.missions import mission_from_enu_path
from cargo_prm.missions.mavlink import items_match, items_to_mission, mission_to_items

HOME = (47.3769, 8.5417, 408.0)


def _items(finish="land"):
    path = [[0, 0, 10.0], [30, 0, 77.4489], [50, 0, 12.3456]]
    return mission_to_items(mission_from_enu_path(path, HOME, hold_s=2.5, finish=finish))


def _as_ardupilot_stores(items):
    """What ArduCopter 4.7 SITL read back (measured): its own home as item 0, centimetre
    altitudes truncated, whole-second holds, waypoint params 2-4 dropped, LAND param4 = 1,
    RTL in frame 0 without coordinates."""
    back = []
    for it in items:
        b = dict(it, params=tuple(it["params"]))
        b["z"] = int(it["z"] * 100) / 100
        p = list(b["params"])
        if it["command"] in (16, 19):
            p[0] = float(int(p[0]))
        if it["command"] == 16:
            p[1:] = [0.0, 0.0, 0.0]
        if it["command"] == 21:
            p[3] = 1.0
        b["params"] = tuple(p)
        if it["command"] == 20:
            b.update(frame=0, x=0, y=0, z=0.0)
        back.append(b)
    back[0] = dict(back[0], x=back[0]["x"] + 123, y=back[0]["y"] - 45, z=410.16)
    return back


def test_a_mission_as_ardupilot_stores_it_verifies():
    for finish in ("land", "rtl"):
        sent = _items(finish)
        back = _as_ardupilot_stores(sent)
        assert items_match(sent, back, home_item=True) is None
        assert items_match(sent, back, home_item=False) is not None  # item 0 moved


def test_real_differences_are_named():
    sent = _items()
    cases = [
        (2, "z", sent[2]["z"] - 0.02, "altitude"),
        (2, "x", sent[2]["x"] + 1, "position"),
        (1, "command", 16, "command"),
        (2, "frame", 0, "frame"),
    ]
    for seq, key, value, word in cases:
        back = _as_ardupilot_stores(sent)
        back[seq] = dict(back[seq], **{key: value})
        problem = items_match(sent, back, home_item=True)
        assert problem is not None and problem.startswith(f"item {seq}: {word}"), problem
    hold = next(i for i, it in enumerate(sent) if it["command"] == 19)
    back = _as_ardupilot_stores(sent)
    back[hold] = dict(back[hold], params=(1.0, 0.0, 0.0, 0.0))
    assert "hold" in items_match(sent, back, home_item=True)
    assert "items read back" in items_match(sent, back[:-1], home_item=True)


def test_int_frame_twins_are_equal_and_round_trip():
    sent = _items()
    back = [dict(it, frame={0: 5, 3: 6}.get(it["frame"], it["frame"])) for it in sent]
    assert items_match(sent, back) is None
    mission = items_to_mission(sent, mission_from_enu_path([[0, 0, 1.0], [1, 0, 1.0]],
                                                           HOME).home)
    assert len(mission.items) == len(sent) - 1
