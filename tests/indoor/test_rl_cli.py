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
