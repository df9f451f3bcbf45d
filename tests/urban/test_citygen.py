"""The shipped city scenes are what the seeded generator makes, at the promised size."""

import importlib.util
import json
from pathlib import Path

import numpy as np

from cargo_prm.resources import scenes_dir
from urban.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]


def _tool():
    spec = importlib.util.spec_from_file_location("make_city", ROOT / "tools/make_city.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_shipped_scenes_match_their_generator(tmp_path):
    _tool().main(["--out", str(tmp_path)])
    for name in ("downtown", "training_block"):
        shipped, fresh = scenes_dir() / "urban" / name, tmp_path / name
        assert json.loads(fresh.with_suffix(".json").read_text()) == \
            json.loads(shipped.with_suffix(".json").read_text())
        a, b = load_scene(shipped.with_suffix(".glb")), load_scene(fresh.with_suffix(".glb"))
        assert np.allclose(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_downtown_is_large_watertight_and_georeferenced():
    scene = load_scene(scenes_dir() / "urban" / "downtown.glb")
    extent = np.ptp(scene.vertices, axis=0)
    assert extent[0] >= 1500 and extent[1] >= 1500
    assert len(scene.buildings()) >= 300
    assert scene.watertight
    assert scene.origin == (47.3769, 8.5417, 408.0)  # Zurich
    assert (scene.vertices[:, 2].max() > 120)  # towers rise above the default band


def test_training_block_is_about_50_m_with_a_few_buildings():
    scene = load_scene(scenes_dir() / "urban" / "training_block.glb")
    extent = np.ptp(scene.vertices, axis=0)
    assert 35 <= extent[0] <= 55 and 35 <= extent[1] <= 55
    assert 2 <= len(scene.buildings()) <= 6
