"""tools/fly_sitl_missions.py: its parsing of what ``cargo-prm fly`` and ``cargo-prm sitl``
print, and (slow) a mission flown through both command lines with the rl guidance."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import fly_sitl_missions as tool  # noqa: E402


def test_the_summary_swings_and_totals_are_read_from_what_the_commands_print(tmp_path):
    out = '{\n  "completion": "landed after the last item started",\n  "items": 6\n}\n' \
          "wrote     telemetry.csv, flight.png\n"
    assert tool.parse_summary(out) == {"completion": "landed after the last item started",
                                       "items": 6}
    assert tool.parse_summary("error: no vehicle\n") is None
    log = tmp_path / "t.csv"
    log.write_text("time_boot_ms,lat,lon,alt_rel,swing_deg\n1,0,0,1,3.5\n2,0,0,1,10.5\n"
                   "3,0,0,1,nan\n4,0,0,1,2\n")
    assert tool.telemetry_swing(log) == (10.5, 1)
    assert tool.telemetry_swing(tmp_path / "none.csv") == (None, 0)
    text = ("sitl      12.0 s  Load swing 10.2 deg over bound\n"
            "sitl      90.0 s  largest load swing 10.41 deg, 1 over the 10 deg bound\n")
    assert tool.OVER_BOUND.findall(text) == ["10.2"]
    assert tool.LARGEST.findall(text) == [("10.41", "1")]
    records = [{"completed": True, "swing_violations": 0, "collisions": 0,
                "max_swing_deg": 5.0, "flight_vehicle_s": 100.0, "distance_m": 1000.0},
               {"completed": False, "swing_violations": 2, "collisions": 1,
                "max_swing_deg": 11.0, "flight_vehicle_s": None, "distance_m": None}]
    t = tool.totals(records)
    assert (t["completed"], t["swing_violations"], t["missions_with_violations"],
            t["collisions"], t["largest_swing_deg"], t["mean_flight_vehicle_s"]) == \
        (1, 2, 1, 1, 11.0, 100.0)


def test_a_missing_mission_is_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "fly_sitl_missions.py"),
                           str(tmp_path / "nope.plan")], capture_output=True, text=True,
                          cwd=ROOT)
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, \
        done.stderr


@pytest.mark.slow
def test_a_mission_flown_through_fly_on_the_sitl_with_the_rl_guidance(tmp_path):
    from cargo_prm.missions import write_mission
    from urban.collision import AltitudeBand
    from urban.delivery import delivery_mission
    from urban.world import UrbanWorld

    world = UrbanWorld.load("training_block", AltitudeBand(10.0, 40.0))
    route = np.array([[-36.0, -36.0, 15.0], [-10.0, -6.0, 26.0], [25.0, 23.0, 22.0],
                      [36.0, 36.0, 15.0]])
    mission = tmp_path / "tb.plan"
    write_mission(mission, delivery_mission(world, route, hold_s=2.0))
    report = tmp_path / "out.json"
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "fly_sitl_missions.py"),
                           str(mission), "--scene", "training_block", "--alt-band", "10,40",
                           "--speedup", "20", "--json", str(report), "--keep",
                           str(tmp_path / "keep")], capture_output=True, text=True, cwd=ROOT,
                          timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    data = json.loads(report.read_text())
    r = data["missions"][0]
    assert data["totals"]["completed"] == 1 and data["controller"] == "rl"
    assert r["completion"] in ("landed after the last item started",
                               "disarmed after the last item started")
    assert r["swing_violations"] == 0 and r["collisions"] == 0
    assert 0 < r["max_swing_deg"] < 10.0 and r["flight_vehicle_s"] > 30.0
    sitl_log = next((tmp_path / "keep").glob("*/sitl.log")).read_text()
    assert "controller rl" in sitl_log and "largest load swing" in sitl_log
