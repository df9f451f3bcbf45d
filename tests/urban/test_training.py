"""tools/train_swingfree.py end to end at toy size: demonstrations, cloning, DAgger, replay
seeding, SB3 updates, shield distillation, chained-flight distillation through the wrapper,
evaluation and the written policy files (which the loader accepts, wrapper included)."""

import json
import runpy
import sys
from pathlib import Path

import numpy as np

from urban.chained import ChainedConfig
from urban.conditions import CONDITIONS
from urban.policy import TorchPolicy
from urban.swingfree import OBS_DIM

SCRIPT = Path(__file__).resolve().parents[2] / "tools" / "train_swingfree.py"


def test_training_from_demonstrations_writes_a_loadable_policy(tmp_path, monkeypatch):
    out = tmp_path / "toy"
    argv = ["--algo", "td3bc", "--steps", "400", "--eval-every", "200", "--envs", "4",
            "--demos", "8", "--dagger", "1", "--bc-epochs", "2", "--freeze-actor", "200",
            "--hidden", "16,16", "--shield-rounds", "2", "--shield-flights", "6",
            "--chained-rounds", "1", "--chained-flights", "6", "--condition-tasks", "4",
            "--out", str(out)]
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), *argv])
    train = runpy.run_path(str(SCRIPT))["main"]
    assert train(argv) == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["obs_dim"] == OBS_DIM and meta["hidden"] == [16, 16]
    assert meta["demonstrations"]["flights"] == 8 and len(meta["demonstrations"]
                                                             ["dagger_rounds"]) == 1
    assert [row["steps"] for row in meta["history"]][0] == 0  # the cloned policy is evaluated
    shield = [row for row in meta["history"] if row.get("stage") == "shield"]
    assert len(shield) == 2 and shield[1]["steps"] > shield[0]["steps"] > 400
    chained = [row for row in meta["history"] if row.get("stage") == "chained"]
    assert [row["round"] for row in chained] == [0, 1]  # before the rounds, then each round
    assert chained[1]["steps"] > chained[0]["steps"] == shield[-1]["steps"]
    assert set(chained[1]["conditions"]) == set(CONDITIONS)
    assert meta["selected"] == chained[-1]  # the distilled policy is the one written
    # it ships with the pass-through approach shaping the training flights flew without,
    # evaluated in a last history row
    assert ChainedConfig.from_dict(meta["chained"]) == ChainedConfig(carrot=15.0,
                                                                     pass_short=0.9,
                                                                     pass_keep=0.75)
    shipped = meta["history"][-1]
    assert shipped["stage"] == "shipped-wrapper" and set(shipped["conditions"]) == set(CONDITIONS)
    state = __import__("torch").load(out.with_suffix(".pt"), weights_only=True)
    assert set(state) == {"0.weight", "0.bias", "2.weight", "2.bias", "4.weight", "4.bias"}
    assert meta["command"].startswith("python tools/train_swingfree.py --algo td3bc")
    assert Path(str(out) + "_curve.png").read_bytes()[:4] == b"\x89PNG"
    policy = TorchPolicy.load(out)
    assert policy.wrapper is not None and policy.wrapper.config.carrot == 15.0
    actions = policy.act(np.zeros((5, OBS_DIM), dtype=np.float32))
    assert actions.shape == (5, 3) and np.all(np.abs(actions) <= 1.0)
