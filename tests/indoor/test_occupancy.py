import numpy as np
import pytest

from indoor import OccupancyMap, inflate
from indoor.occupancy import inflation_cells


def test_inflation_marks_every_cell_within_the_radius():
    occ = np.zeros((21, 21), bool)
    occ[10, 10] = True
    grid = OccupancyMap(occ, 0.1)
    inflated = inflate(grid, 0.3)  # three cells
    iy, ix = np.mgrid[0:21, 0:21]
    disc = (ix - 10) ** 2 + (iy - 10) ** 2 <= 9
    assert np.array_equal(inflated.occupied, disc)


def test_radius_rounds_up_to_whole_cells_like_matlab():
    assert inflation_cells(0.02, 1.0) == 1  # the paper's 0.02-unit robot: one cell
    assert inflation_cells(0.2, 0.1) == 2
    assert inflation_cells(0.0, 0.1) == 0
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True
    plus = inflate(OccupancyMap(occ, 1.0), 0.02).occupied
    assert plus.sum() == 5 and plus[1, 2] and plus[2, 1] and not plus[1, 1]


def test_zero_radius_and_empty_maps_are_unchanged():
    occ = np.zeros((4, 4), bool)
    assert not inflate(OccupancyMap(occ), 1.0).occupied.any()
    occ[1, 1] = True
    assert np.array_equal(inflate(OccupancyMap(occ), 0.0).occupied, occ)


def test_negative_radius_is_rejected():
    from cargo_prm import InputError

    with pytest.raises(InputError):
        inflate(OccupancyMap(np.zeros((2, 2), bool)), -1.0)
