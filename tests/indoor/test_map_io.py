"""Each map format: a known cell lands at its known metric coordinate; malformed files fail."""

import numpy as np
import pytest
from PIL import Image

from cargo_prm import InputError
from indoor import GridChecker
from indoor.map_io import load_map

# 3 rows x 4 columns, top row first; the single occupied cell is row 0 (top), column 1
MATRIX = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=np.uint8)


def _occupied_centre(grid):
    iy, ix = np.argwhere(grid.occupied)[0]
    return grid.cell_center(ix, iy)


def test_matlab_logical_matrix_text_and_csv(tmp_path):
    (tmp_path / "m.txt").write_text("0 1 0 0\n0 0 0 0\n0 0 0 0\n")
    (tmp_path / "m.csv").write_text("0,1,0,0\n0,0,0,0\n0,0,0,0\n")
    for name in ("m.txt", "m.csv"):
        grid = load_map(tmp_path / name, resolution=0.5)
        # MATLAB: M(1, 2) is the cell centred at x = (2 - 0.5) / res, y = (rows - 0.5) / res
        # with res in cells per metre (here 2): (0.75, 1.25)
        assert np.allclose(_occupied_centre(grid), [0.75, 1.25])
        assert (grid.width, grid.height) == (2.0, 1.5)
        assert not GridChecker(grid).points_free(np.array([[0.75, 1.25]]))[0]
        assert GridChecker(grid).points_free(np.array([[0.75, 0.25]]))[0]


def test_npy_matrix(tmp_path):
    np.save(tmp_path / "m.npy", MATRIX.astype(bool))
    grid = load_map(tmp_path / "m.npy", resolution=1.0, origin=(10.0, -5.0))
    assert np.allclose(_occupied_centre(grid), [11.5, -2.5])


@pytest.mark.parametrize("suffix", [".png", ".pgm"])
def test_images_dark_is_occupied(tmp_path, suffix):
    pixels = np.where(MATRIX == 1, 10, 250).astype(np.uint8)
    Image.fromarray(pixels, mode="L").save(tmp_path / f"m{suffix}")
    grid = load_map(tmp_path / f"m{suffix}", resolution=0.1)
    assert grid.occupied.sum() == 1
    assert np.allclose(_occupied_centre(grid), [0.15, 0.25])


def _ros(tmp_path, pixels, **keys):
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(tmp_path / "map.pgm")
    meta = {"image": "map.pgm", "resolution": 0.05, "origin": [-1.0, 2.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, **keys}
    text = "\n".join(f"{k}: {v}" for k, v in meta.items()) + "\n"
    (tmp_path / "map.yaml").write_text(text)
    return tmp_path / "map.yaml"


def test_ros_map_server_yaml_origin_and_thresholds(tmp_path):
    # map_server: p = (255 - value) / 255; occupied above 0.65, free below 0.196
    pixels = np.full((3, 4), 254)
    pixels[0, 1] = 0  # occupied, top row
    pixels[2, 3] = 205  # p = 0.196...: unknown -> occupied for planning
    grid = load_map(_ros(tmp_path, pixels))
    assert grid.resolution == 0.05 and grid.origin == (-1.0, 2.0)
    centres = grid.cell_center(*np.nonzero(grid.occupied)[::-1])
    # pixel (row 0, col 1) -> x = -1 + 1.5 * 0.05, y = 2 + (3 - 0.5) * 0.05
    assert np.allclose(sorted(centres.tolist()), sorted([[-0.925, 2.125], [-0.825, 2.025]]))


def test_ros_negate_flips_the_meaning_of_grey(tmp_path):
    pixels = np.full((3, 4), 1)
    pixels[0, 1] = 255
    grid = load_map(_ros(tmp_path, pixels, negate=1))
    assert grid.occupied.sum() == 1
    assert np.allclose(_occupied_centre(grid), [-0.925, 2.125])


def test_shipped_office_map_is_100_by_60_metres_at_10_cm():
    from cargo_prm.resources import scenes_dir

    grid = load_map(scenes_dir() / "indoor" / "office.yaml")
    assert (grid.cols, grid.rows, grid.resolution) == (1000, 600, 0.1)
    assert (grid.width, grid.height) == pytest.approx((100.0, 60.0))


@pytest.mark.parametrize(
    "name,content,message",
    [
        ("bad.txt", "0 1 2\n0 0 0\n", "not 0 or 1"),
        ("ragged.txt", "0 1 0\n0 0\n", "not rectangular"),
        ("empty.txt", "\n# only a comment\n", "empty"),
        ("map.xyz", "0 1\n", "unknown extension"),
        ("bad.png", "not an image", "not a readable image"),
        ("bad.npy", "garbage", "not a readable .npy"),
        ("bad.yaml", "image: [unclosed\n", "not valid YAML"),
        ("noimg.yaml", "image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "does not exist"),
        ("keys.yaml", "image: x.pgm\n", "lacks"),
        ("rot.yaml", "image: x.pgm\nresolution: 0.1\norigin: [0, 0, 0.5]\n", "rotated"),
    ],
)
def test_malformed_maps_are_one_line_input_errors(tmp_path, name, content, message):
    (tmp_path / name).write_text(content)
    with pytest.raises(InputError, match=message) as info:
        load_map(tmp_path / name)
    assert "\n" not in str(info.value)


def test_missing_map_file(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_map(tmp_path / "nope.txt")


def test_slam_map_mostly_unknown_grey_does_not_warn(tmp_path):
    """Unknown cells (205 in trinary mode) are not occupied cells for the photo/occupied check."""
    pixels = np.full((100, 100), 205)
    pixels[30:70, 30:70] = 254
    pixels[0, :] = 0
    warnings = []
    grid = load_map(_ros(tmp_path, pixels, mode="trinary"), warn=warnings.append)
    assert warnings == []
    assert grid.occupied.sum() > 0.8 * 100 * 100  # unknown still blocks planning


def test_mostly_occupied_ros_map_warns_with_its_threshold(tmp_path):
    pixels = np.full((100, 100), 205)
    pixels[30:70, 30:70] = 0
    pixels[30:70, 30:40] = 254
    warnings = []
    load_map(_ros(tmp_path, pixels, mode="trinary"), warn=warnings.append)
    assert len(warnings) == 1 and "is mostly occupied: 75% of its known (not unknown) cells" \
        in warnings[0] and "darker than the occupied_thresh 0.65" in warnings[0]
    assert "mid-grey" not in warnings[0]
