"""``cargo-prm urban eval-prm`` end to end on the shipped training_block (seconds: 3 short
queries, 2 rollouts per edge, the network alone) and its bad inputs."""

import json

import pytest

from cargo_prm.missions import read_mission
from tests.cli_helpers import one_line, run

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL = ["--scene", "training_block", "--alt-band", "10,40", "--min-distance", "60",
         "--nodes", "60", "--connection-distance", "20", "--sl-nodes", "100",
         "--sl-connection-distance", "30", "--rollouts", "2", "--no-shield", "--quiet"]


def test_eval_prm_reports_every_method_and_writes_the_missions(tmp_path, capsys):
    report, missions = tmp_path / "r.json", tmp_path / "missions"
    code, text, err = run(capsys, "urban", "eval-prm", *SMALL, "--queries", "3", "--seed",
                          "10200", "--json", str(report), "--missions-dir", str(missions))
    assert code == 0, err
    data = json.loads(report.read_text())
    assert data["seed"] == 10200 and data["seed_set"] == "selection"
    for method in ("agent on PRM-SL", "agent on PRM-RL", "PD on PRM-SL"):
        m = data["methods"][method]
        assert 0.0 <= m["success"] <= 1.0 and method in text
        counted = (m["reached"] + m["bound_violations"] + m["collisions_building"]
                   + m["collisions_band"] + m["collisions_other"] + m["timeouts"]
                   + m["no_path"])
        assert counted == 3 == len(m["per_query"])
        if m["mean_path_length_m"] is not None:
            assert m["min_path_length_m"] >= 60.0  # the routes are at least the query's gap
    rl = data["roadmaps"]["prm-rl"]
    assert 0 < rl["judged"] < rl["candidates"] and rl["kept"] <= rl["judged"]
    assert len(data["prm_rl_queries"]) == 3
    assert all(q["bridge_nodes"] >= 0 for q in data["prm_rl_queries"])
    # the naive PD swings the load past the bound on these routes (issue 9's finding)
    assert data["methods"]["PD on PRM-SL"]["bound_violations"] > 0
    plans = sorted(missions.glob("query_*.plan"))
    answered = [q for q in data["prm_rl_queries"] if q["success_probability"] is not None]
    assert len(plans) == len(answered) > 0
    mission = read_mission(plans[0])
    kinds = [it.kind.value for it in mission.items]
    assert kinds[0] == "takeoff" and kinds[-1] == "land"


@pytest.mark.parametrize("extra,message", [
    (["--json", "r.txt"], "must end in .json"),
    (["--connection-distance", "80"], "longer than the 60 m"),
    (["--min-distance", "5000"], "no two points"),
    (["--threshold", "1.5"], r"threshold must lie in \(0, 1\]"),
    (["--missions-dir", "afile"], "is a file"),
    (["--json", "nowhere/r.json"], "does not exist"),
    (["--policy", "/nope/p"], "needs"),
])
def test_eval_prm_bad_input(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    code, _, err = run(capsys, "urban", "eval-prm", *SMALL, "--queries", "1", *extra)
    assert code == 2, err
    assert pytest.importorskip("re").search(message, one_line(err))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_eval_prm_seeds_are_declared_and_disjoint():
    from urban.seeds import (
        PRM_REPORT_SEED,
        PRM_REPORT_SEEDS,
        PRM_SELECTION_SEEDS,
        condition_seed,
        seed_kind,
    )

    assert PRM_REPORT_SEED in PRM_REPORT_SEEDS
    chosen = set(PRM_SELECTION_SEEDS)
    conditions = {condition_seed(c, "report", r) + k for c in range(7) for r in range(500)
                  for k in (0, 1)}
    for seed in PRM_REPORT_SEEDS:  # the seed and the flights' seed + 1
        assert seed_kind(seed) == seed_kind(seed + 1) == "report"
        assert not {seed, seed + 1} & (chosen | conditions)
    assert all(seed_kind(s) == "selection" for s in chosen)


def test_drawn_query_ends_leave_the_agent_s_at_rest_tolerance_of_room():
    import numpy as np

    from urban.collision import AltitudeBand
    from urban.end_room import ends_have_room
    from urban.eval_prm import draw_queries
    from urban.world import UrbanWorld

    world = UrbanWorld.load("training_block", AltitudeBand(10.0, 40.0))
    starts, goals = draw_queries(world, 40, 60.0, np.random.default_rng([10200, 1]))
    assert ends_have_room(world.checker, np.concatenate([starts, goals])).all()
    # ends drawn without the rule would not all have it: the rule is not idle here
    pts = world.space.sample(4000, np.random.default_rng(0))
    pts = pts[world.checker.points_free(pts)]
    assert not ends_have_room(world.checker, pts).all()
