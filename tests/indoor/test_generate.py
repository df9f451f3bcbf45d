"""The shipped maps are exactly what the seeded generator makes (their provenance)."""

import importlib.util
from pathlib import Path

import numpy as np

from cargo_prm.resources import scenes_dir
from indoor.generate import SMALL_QUERIES, office_map, small_map
from indoor.map_io import load_map

ROOT = Path(__file__).resolve().parents[2]


def _tool():
    spec = importlib.util.spec_from_file_location("make_maps", ROOT / "tools/make_indoor_maps.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_shipped_small_maps_match_their_generator_seeds():
    tool = _tool()
    for name, (level, seed) in tool.SEEDS.items():
        shipped = load_map(scenes_dir() / "indoor" / f"{name}.txt")
        assert np.array_equal(shipped.occupied[::-1], small_map(level, seed).astype(bool))
        assert shipped.occupied.shape == (26, 27)


def test_complexity_rises_with_level():
    occupied = [small_map(level, 5).mean() for level in (1, 2, 3)]
    assert occupied[0] < occupied[1] < occupied[2]


def test_shipped_office_matches_generator(tmp_path):
    tool = _tool()
    shipped = load_map(scenes_dir() / "indoor" / "office.yaml")
    assert np.array_equal(shipped.occupied[::-1], office_map(tool.OFFICE_SEED))
    tool.main(["--out", str(tmp_path)])
    assert (tmp_path / "env2.txt").read_text() == (scenes_dir() / "indoor/env2.txt").read_text()
    assert (tmp_path / "office.yaml").read_text() == \
        (scenes_dir() / "indoor/office.yaml").read_text()


def test_query_cells_are_free_in_every_small_map():
    for level in (1, 2, 3):
        grid = small_map(level, 1)[::-1]
        for pair in SMALL_QUERIES:
            for x, y in pair:
                assert grid[y, x] == 0
