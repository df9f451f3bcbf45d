"""flight.png: the planned track with its vertical legs, buildings from a view, one PNG."""

import numpy as np
import pytest

from cargo_prm.flight_plot import delivery_point, flight_figure, planned_track, plot_flight
from cargo_prm.missions import mission_from_enu_path

ORIGIN = (47.0, 8.0, 400.0)
PATH = np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 40.0], [100.0, 80.0, 35.0]])


@pytest.mark.parametrize("finish", ["land", "rtl"])
def test_planned_track_climbs_flies_and_comes_down(finish):
    mission = mission_from_enu_path(PATH, ORIGIN, hold_s=3.0, finish=finish)
    track = planned_track(mission)
    assert np.allclose(track[0], 0) and np.allclose(track[1], [0, 0, 30], atol=0.01)
    assert np.allclose(track[2:5], PATH, atol=0.01)  # take-off point, then the waypoints
    assert np.allclose(delivery_point(mission), PATH[-1], atol=0.01)
    if finish == "land":
        assert np.allclose(track[-1], [100, 80, 0], atol=0.01)
    else:  # back at the goal's height, then down at home
        assert np.allclose(track[-2], [0, 0, 35], atol=0.01) and np.allclose(track[-1], 0)


class Block:
    """One 20 m building east of home, 40-60 m east, -10-10 m north."""

    def __init__(self):
        self.asked = []

    def footprints(self):
        tris = np.array([[[40, -10], [60, -10], [60, 10]], [[40, -10], [60, 10], [40, 10]]],
                        dtype=float)
        return tris, np.array([20.0, 20.0])

    def roof_heights(self, xy):
        self.asked.append(xy)
        inside = (xy[:, 0] >= 40) & (xy[:, 0] <= 60) & (np.abs(xy[:, 1]) <= 10)
        return np.where(inside, 20.0, 0.0)


def test_picture_has_title_buildings_and_both_tracks(tmp_path):
    mission = mission_from_enu_path(PATH, ORIGIN, name="block delivery")
    flown = np.array([[0, 0, 0], [0, 0, 30], [50, 1, 38], [100, 1, 40], [100, 80, 35],
                      [100, 80, 0]], dtype=float)
    log = [{"time_boot_ms": 1000 * i, "swing_deg": s} for i, s in enumerate([0, 3, 12, 4, 1, 0])]
    view = Block()
    target = tmp_path / "flight.png"
    plot_flight(target, mission, flown, log, buildings=view)
    assert target.read_bytes()[:4] == b"\x89PNG"
    profile_xy = view.asked[0]  # the roofs were looked up along the flown track
    assert profile_xy[0] == pytest.approx([0, 0]) and profile_xy[-1] == pytest.approx([100, 80])
    fig = flight_figure(mission, flown, log, buildings=view)
    top, profile, swing = fig.axes[:3]

    def labels(ax):
        return [t.get_text() for t in ax.get_legend().get_texts()]

    assert {"planned", "flown", "home (take-off)", "delivery point"} <= set(labels(top))
    assert len(top.collections[0].get_paths()) == 2  # the building's footprint
    assert labels(profile)[0] == "buildings below the flown track"
    assert {"over the bound", "bound 10 deg"} <= set(labels(swing))
    title = fig._suptitle.get_text()
    assert title.startswith("block delivery: 4 items") and "largest swing 12.0 deg" in title
    # the legends lie below their axes, never over the data
    fig.canvas.draw()
    for ax in (top, profile, swing):
        legend_box = ax.get_legend().get_window_extent()
        assert legend_box.y1 <= ax.get_window_extent().y0 + 1e-6


def test_swing_panel_says_when_the_vehicle_reports_no_swing(tmp_path):
    """ArduCopter has no load sensor: its rows carry NaN swing; the panel says so in words."""
    mission = mission_from_enu_path(PATH, ORIGIN, name="copter")
    flown = np.array([[0, 0, 0], [0, 0, 30], [100, 1, 40], [100, 80, 0]], dtype=float)
    log = [{"time_boot_ms": 1000 * i, "swing_deg": float("nan")} for i in range(4)]
    fig = flight_figure(mission, flown, log)
    swing = fig.axes[2]
    texts = [t.get_text() for t in swing.texts]
    assert texts == ["swing not reported by this vehicle"]
    assert not swing.lines and swing.get_legend() is None  # no empty curve, no bound line
    assert "swing not reported" in fig._suptitle.get_text()
    assert flight_figure(mission, flown, []).axes[2].texts[0].get_text() == \
        "no telemetry was logged"
    reported = flight_figure(mission, flown, [{"time_boot_ms": 0, "swing_deg": 2.0}]).axes[2]
    assert not reported.texts and reported.lines  # a reported swing is drawn as before
    plot_flight(tmp_path / "f.png", mission, flown, log)
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
