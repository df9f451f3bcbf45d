"""``cargo-prm indoor`` with the RL local planner: bad input is one line with exit code 2."""

import json

import pytest
import torch

from cargo_prm.torch_policy import build_actor
from tests.cli_helpers import one_line, run


def _policy(tmp_path, obs_dim=12, robot="indoor-diffdrive", name="p"):
    actor = build_actor(obs_dim, 2, [8])
    torch.save(actor.state_dict(), tmp_path / f"{name}.pt")
    meta = {"robot": robot, "obs_dim": obs_dim, "act_dim": 2, "hidden": [8]}
    (tmp_path / f"{name}.json").write_text(json.dumps(meta))
    return tmp_path / name


@pytest.mark.parametrize("argv, message", [
    (["--rollouts", "0"], "--rollouts"),
    (["--threshold", "1.5"], "--threshold"),
    (["--threshold", "nan"], "--threshold"),
    (["--confidence", "0"], "--confidence"),
    (["--objective", "fastest"], "--objective"),
    (["--policy", "/nonexistent/policy"], "needs policy.pt and policy.json"),
    (["--policy", "urban/policies/swingfree_td3bc"], "not the indoor diff-drive robot"),
    (["--robot-radius", "0"], "positive --robot-radius"),
])
def test_bad_rl_input_is_one_line_exit_2(capsys, argv, message):
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", *argv)
    assert code == 2 and message in one_line(err)


def test_policy_for_another_observation_size(tmp_path, capsys):
    stem = _policy(tmp_path, obs_dim=20)
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2 and "expects 20 observations" in one_line(err)


def test_corrupt_policy_file(tmp_path, capsys):
    stem = _policy(tmp_path)
    (tmp_path / "p.pt").write_bytes(b"not a torch file")
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2 and "unreadable" in one_line(err)


@pytest.mark.parametrize("argv, message", [
    (["eval-agent", "--tasks", "0"], "--tasks"),
    (["eval-agent", "--policy", "/nope/x"], "needs x.pt and x.json"),
    (["eval-agent", "--json", "/nonexistent/dir/out.json"], "does not exist"),
    (["eval-prm", "--queries", "-3"], "--queries"),
    (["eval-prm", "--min-distance", "0"], "--min-distance"),
    (["eval-prm", "--map", "/nonexistent/map.txt"], "map"),
])
def test_bad_eval_input_is_one_line_exit_2(capsys, argv, message):
    code, _, err = run(capsys, "indoor", *argv)
    assert code == 2 and message in one_line(err)


def test_plan_refuses_an_unwritable_output_before_any_work(capsys):
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl",
                       "--out", "/nonexistent/dir/path.json")
    assert code == 2 and "does not exist" in one_line(err)


def test_plan_with_the_shipped_policy_end_to_end(tmp_path, capsys):
    out_json, plot = tmp_path / "path.json", tmp_path / "plan.png"
    roadmap = tmp_path / "rl.npz"
    argv = ["indoor", "plan", "--local-planner", "rl", "--start", "3,3", "--goal", "8,4.5",
            "--nodes", "40", "--connection-distance", "6", "--rollouts", "6", "--confidence", "1",
            "--threshold", "0.8", "--out", str(out_json), "--plot", str(plot),
            "--roadmap", str(roadmap)]
    code, out, _ = run(capsys, *argv)
    assert code == 0, out
    assert "PRM-RL, directed" in out and "flight    reached" in out
    doc = json.loads(out_json.read_text())
    assert doc["meta"]["local_planner"] == "rl" and doc["meta"]["flight"]["outcome"] == "reached"
    assert doc["waypoints"][0] == [3.0, 3.0] and doc["waypoints"][-1] == [8.0, 4.5]
    assert plot.read_bytes()[:4] == b"\x89PNG" and roadmap.exists()
    # the saved roadmap is loaded again, and refused for other rollout settings
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "loaded from" in out
    code, _, err = run(capsys, *argv[:-1], str(roadmap), "--rollouts", "7")
    assert code == 2 and "was built for another" in one_line(err)


def test_eval_agent_reports_every_map_and_writes_json(tmp_path, capsys):
    target = tmp_path / "agent.json"
    code, out, _ = run(capsys, "indoor", "eval-agent", "--tasks", "12", "--policy",
                       "indoor/policies/diffdrive_nav", "--json", str(target))
    assert code == 0 and "diffdrive_nav" in out
    doc = json.loads(target.read_text())
    row = next(iter(doc["agents"].values()))
    assert row["all"]["tasks"] == 12 and len(row["per_map"]) == 4
    assert 0.0 <= row["all"]["success"] <= 1.0
    assert row["all"]["collisions"] + row["all"]["timeouts"] <= 12


@pytest.mark.slow
def test_eval_prm_on_one_small_map(tmp_path, capsys):
    target = tmp_path / "prm.json"
    code, out, _ = run(capsys, "indoor", "eval-prm", "--map", "scenes/indoor/env1.txt",
                       "--queries", "6", "--nodes", "120", "--rollouts", "10",
                       "--confidence", "1", "--threshold", "0.8", "--json", str(target))
    assert code == 0
    doc = json.loads(target.read_text())
    group = next(iter(doc["groups"].values()))
    assert set(group) >= {"rl-only", "prm-sl", "prm-rl", "roadmaps"}
    assert group["prm-rl"]["queries"] == 6
    assert group["roadmaps"]["prm-rl"]["nodes"] == group["roadmaps"]["prm-sl"]["nodes"] == 120
