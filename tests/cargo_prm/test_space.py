import numpy as np
import pytest

from cargo_prm import InputError, Space


def test_sampling_is_seeded_and_inside_bounds():
    space = Space(np.array([-1.0, 2.0, 0.0]), np.array([1.0, 5.0, 10.0]))
    a = space.sample(1000, np.random.default_rng(7))
    b = space.sample(1000, np.random.default_rng(7))
    assert a.shape == (1000, 3)
    assert np.array_equal(a, b)
    assert space.contains(a).all()
    assert not np.array_equal(a, space.sample(1000, np.random.default_rng(8)))


def test_weighted_metric_and_scaling_agree():
    space = Space(np.zeros(2), np.ones(2) * 10, weights=np.array([1.0, 4.0]))
    a, b = np.array([[0.0, 0.0]]), np.array([[3.0, 2.0]])
    assert space.distance(a, b)[0] == pytest.approx(np.sqrt(9 + 16))
    assert np.linalg.norm(space.scaled(a) - space.scaled(b)) == pytest.approx(5.0)
    assert Space.from_dict(space.to_dict()).distance(a, b)[0] == pytest.approx(5.0)


@pytest.mark.parametrize("low,high", [([0, 0], [0, 1]), ([0], [1, 2]), ([0, np.nan], [1, 1])])
def test_bad_bounds_are_input_errors(low, high):
    with pytest.raises(InputError):
        Space(np.array(low, float), np.array(high, float))
