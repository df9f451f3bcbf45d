"""``cargo-prm indoor`` with the RL local planner: bad input is one line with exit code 2."""

import json
import pickle
from pathlib import Path

import numpy as np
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
    (["--confidence", "0.3"], "--confidence"),
    (["--confidence", "1.2"], "--confidence"),
    (["--objective", "fastest"], "--objective"),
    (["--policy", "/nonexistent/policy"], "needs policy.pt and policy.json"),
    (["--policy", "urban/policies/swingfree_td3bc"],
     "not an indoor diff-drive policy (robot field missing)"),
    (["--robot-radius", "0.45"], "radius 0.2 m, this robot has 0.45 m; pass --robot-radius 0.2"),
    (["--robot-radius", "0"], "positive --robot-radius"),
])
def test_bad_rl_input_is_one_line_exit_2(capsys, argv, message):
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", *argv)
    assert code == 2 and message in one_line(err)


def test_policy_for_another_observation_size(tmp_path, capsys):
    stem = _policy(tmp_path, obs_dim=20)
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2 and "expects 20 observations" in one_line(err)


def test_policy_for_another_speed_limit(tmp_path, capsys):
    stem = _policy(tmp_path)
    meta = json.loads((tmp_path / "p.json").read_text())
    meta["robot_params"] = {"radius": 0.2, "v_max": 0.5, "omega_max": 0.5, "dt": 0.1}
    (tmp_path / "p.json").write_text(json.dumps(meta))
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2 and "robot v_max 0.5 m/s, this robot has 0.3 m/s" in one_line(err)


def test_malicious_pickle_is_refused_in_one_line_without_warnings(tmp_path, capsys, recwarn):
    stem = _policy(tmp_path)
    (tmp_path / "p.pt").write_bytes(pickle.dumps(_Evil(tmp_path / "pwned"), protocol=4))
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2 and "unreadable (UnpicklingError)" in one_line(err)
    assert not (tmp_path / "pwned").exists()
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]


class _Evil:
    """Unpickling it would create a file: ``weights_only`` must refuse it."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_weights_shaped_unlike_the_json_name_the_tensor(tmp_path, capsys):
    stem = _policy(tmp_path)
    torch.save(build_actor(12, 2, [16]).state_dict(), tmp_path / "p.pt")
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", "--policy", str(stem))
    assert code == 2
    assert "tensor 0.weight has shape (16, 12) in p.pt but the JSON's architecture needs " \
           "(8, 12)" in one_line(err)


def test_failed_flight_on_an_existing_path_exits_4(tmp_path, capsys, monkeypatch):
    import indoor.evaluation as evaluation

    real = evaluation.fly_paths

    class Still:  # the robot stands still: the leg times out for real
        def act(self, obs):
            return np.column_stack([-np.ones(len(obs)), np.zeros(len(obs))])

    monkeypatch.setattr(evaluation, "fly_paths",
                        lambda world, policy, *a, **k: real(world, Still(), *a, **k))
    out_json = tmp_path / "path.json"
    code, out, _ = run(capsys, "indoor", "plan", "--local-planner", "rl", "--start", "3,3",
                       "--goal", "8,4.5", "--nodes", "40", "--connection-distance", "6",
                       "--rollouts", "6", "--confidence", "1", "--threshold", "0.8",
                       "--out", str(out_json))
    assert code == 4, out
    assert "flight    timeout" in out
    assert json.loads(out_json.read_text())["meta"]["flight"]["outcome"] == "timeout"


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
    (["eval-prm", "--sampler", "gaussian"], "--sampler"),
    (["eval-prm", "--bridge-share", "1.5"], "--bridge-share"),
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
    stem = Path("indoor/policies/diffdrive_nav").resolve()  # absolute: stored repo-relative
    code, out, _ = run(capsys, "indoor", "eval-agent", "--tasks", "12", "--policy",
                       str(stem), "--json", str(target))
    assert code == 0 and "diffdrive_nav" in out
    doc = json.loads(target.read_text())
    row = next(iter(doc["agents"].values()))
    assert row["policy"] == "indoor/policies/diffdrive_nav"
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


def test_eval_agent_counts_every_task_in_its_progress():
    import io

    from cargo_prm.progress import Progress
    from indoor.evaluation import eval_agents

    stream = io.StringIO()
    eval_agents(["indoor/policies/diffdrive_nav"], 8, 0,
                progress=Progress(stream=stream, interval_s=0.0))
    lines = stream.getvalue().splitlines()
    assert lines and lines[-1].startswith("diffdrive_nav (SAC) tasks: done, 8 tasks in"), lines


def test_shown_paths_are_repo_relative_inside_the_repo_only(tmp_path):
    from indoor.evaluation import REPO_ROOT, shown_path

    assert shown_path(REPO_ROOT / "scenes" / "indoor" / "env2.txt") == "scenes/indoor/env2.txt"
    assert shown_path(tmp_path / "m.txt") == str(tmp_path / "m.txt")


@pytest.mark.parametrize("argv, message", [
    (["--local-planner", "sl", "--lazy"], "--lazy goes with --local-planner rl"),
    (["--local-planner", "sl", "--workers", "2", "--min-reliability", "0.9"],
     "--min-reliability and --workers go with --local-planner rl"),
    (["--objective", "reliability", "--min-reliability", "0.9"], "use it with --objective cost"),
    (["--min-reliability", "1.5"], "--min-reliability"),
    (["--workers", "0"], "--workers"),
    (["--workers", "2", "--ray-address", "auto"], "not allowed with argument"),
    (["--lazy", "--eager"], "not allowed with argument"),
    (["--ray-address", "nonsense"], "is not HOST:PORT"),
    (["--ray-address", "127.0.0.1:1"], "no Ray cluster answers at 127.0.0.1:1"),
])
def test_bad_scale_options_are_one_line_exit_2(capsys, argv, message):
    code, _, err = run(capsys, "indoor", "plan", "--local-planner", "rl", *argv)
    assert code == 2 and message in one_line(err)


def test_lazy_plan_validates_only_what_the_path_needs_and_caches_it(tmp_path, capsys):
    from cargo_prm import Roadmap
    from cargo_prm.lazy import LazyRoadmap

    roadmap = tmp_path / "lazy.npz"
    argv = ["indoor", "plan", "--local-planner", "rl", "--start", "3,3", "--goal", "9,4",
            "--nodes", "120", "--connection-distance", "3", "--rollouts", "6", "--confidence",
            "1", "--threshold", "0.8", "--roadmap", str(roadmap), "--lazy", "--quiet"]
    code, out, _ = run(capsys, *argv)
    assert code == 0, out
    first = LazyRoadmap.load(roadmap)
    assert 0 < first.n_validated < 0.2 * first.n_candidates
    assert Roadmap.load(roadmap).n_edges == int((first.validated & first.ok).sum())
    code, out, _ = run(capsys, *argv)  # the cached verdicts answer the same query
    assert code == 0 and "searches, 0 roadmap and" in out and "loaded from" in out
    assert LazyRoadmap.load(roadmap).n_validated == first.n_validated
    code, out, _ = run(capsys, *argv, "--min-reliability", "0.99")
    assert code == 0 and "success probability 1.000" in out
