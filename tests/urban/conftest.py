import numpy as np
import pytest
import trimesh

from urban.scene import Scene


def box_scene(boxes, ground_z=0.0):
    """A scene of axis-aligned boxes given as (xmin, ymin, zmin, xmax, ymax, zmax)."""
    parts = []
    for b in boxes:
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        m = trimesh.creation.box(extents=hi - lo)
        m.apply_translation((lo + hi) / 2)
        parts.append(m)
    merged = trimesh.util.concatenate(parts)
    return Scene(np.asarray(merged.vertices), np.asarray(merged.faces, dtype=np.int64),
                 (47.0, 8.0, 400.0), ground_z, "boxes", "test")


@pytest.fixture
def city_scene():
    # a 20 m tall building, a thin 0.1 m wall, and a wide block, on a 200 m square lot
    return box_scene([(-100, -100, 0, -98, -98, 1),  # corner posts give the scene its extent
                      (98, 98, 0, 100, 100, 1),
                      (0, 0, 0, 20, 20, 20),
                      (40, -50, 0, 40.1, 50, 60),
                      (-60, 30, 0, -20, 60, 35)])


@pytest.fixture(scope="module")
def world():
    """The PRM-RL tests' world: a 200 m lot (band 10-120 m) with a 20 m square, 30 m tall
    building at (0..20, 0..20) and a 0.1 m thin wall at x = 40, and PRM-SL's planner."""
    from cargo_prm.local_planner import StraightLine
    from urban.collision import AltitudeBand, UrbanChecker
    from urban.world import UrbanWorld

    scene = box_scene([(-100, -100, 0, -98, -98, 1), (98, 98, 0, 100, 100, 1),
                       (0, 0, 0, 20, 20, 30), (40, -50, 0, 40.1, 50, 60)])
    checker = UrbanChecker(scene, band=AltitudeBand(10.0, 120.0))
    return UrbanWorld(scene, checker, StraightLine(checker.space(), checker), {})


@pytest.fixture(scope="module")
def net():
    """The shipped swing-free network alone (no shield), inside its wrapper."""
    from urban.prm_rl import load_agent

    return load_agent(shield=False)


@pytest.fixture(scope="module")
def one_torch_thread():
    """Torch on one thread for the module, as the PRM-RL command lines run it
    (:func:`cargo_prm.torch_policy.single_thread_torch`)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
