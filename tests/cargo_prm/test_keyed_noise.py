"""Counter-based noise: the compiled draws equal the numpy reference, depend only on (key,
counter), and are uniform / standard normal."""

import numpy as np

from cargo_prm.keyed_noise import edge_keys, keyed_normal, keyed_uniform, keyed_uniform_numpy


def test_compiled_uniforms_are_the_numpy_reference_bit_for_bit():
    keys = edge_keys(3, np.random.default_rng(0).normal(size=(50, 2)), np.zeros((50, 2)), 7)
    for counter in (0, 1, 17, 1 << 40, (1 << 40) + 1, 2**63 + 5):
        assert np.array_equal(keyed_uniform(keys, counter, 9),
                              keyed_uniform_numpy(keys, counter, 9))


def test_normals_are_box_muller_of_the_uniforms():
    keys = np.arange(1000, dtype=np.uint64) * np.uint64(0x9E3779B1)
    u = keyed_uniform_numpy(keys, 4, 6)
    ref = np.sqrt(-2.0 * np.log(u[:, :3])) * np.cos(2.0 * np.pi * u[:, 3:])
    assert np.allclose(keyed_normal(keys, 4, 3), ref, rtol=0, atol=1e-12)


def test_a_robots_draws_do_not_depend_on_its_batch_and_look_right():
    keys = np.arange(20_000, dtype=np.uint64) + np.uint64(99)
    whole = keyed_normal(keys, 5, 2)
    part = keyed_normal(keys[[7, 3, 19_999]], 5, 2)
    assert np.array_equal(part, whole[[7, 3, 19_999]])
    assert abs(whole.mean()) < 0.02 and abs(whole.std() - 1.0) < 0.02
    assert not np.array_equal(keyed_normal(keys, 6, 2), whole)  # the counter matters
    u = keyed_uniform(keys, 5, 1)[:, 0]
    assert 0.0 < u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.01
