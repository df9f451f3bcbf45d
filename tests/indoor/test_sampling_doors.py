"""Bridge-test nodes on indoor maps: door-crossing roadmap edges that uniform nodes miss, and
eval-prm's per-map sampler defaults."""

from argparse import Namespace

import numpy as np

from cargo_prm import Roadmap
from cargo_prm.sampling import NodeSampler
from indoor.occupancy import OccupancyMap
from indoor.world import IndoorWorld


def _two_rooms() -> IndoorWorld:
    """12 m x 6 m at 0.1 m, walled, split at x = 6 m by a 0.1 m wall with a 1 m door at
    y = 2.5-3.5 m."""
    g = np.zeros((60, 120), dtype=bool)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    g[:, 60] = True
    g[25:35, 60] = False
    return IndoorWorld.from_map(OccupancyMap(g, 0.1, (0.0, 0.0), "two rooms"), 0.2)


def _crossings(rm: Roadmap) -> np.ndarray:
    a, b = rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]]
    return np.flatnonzero((a[:, 0] - 6.05) * (b[:, 0] - 6.05) < 0)


def test_bridge_nodes_give_straight_edges_through_the_door():
    world = _two_rooms()
    nodes, kind = NodeSampler("bridge", bridge_share=0.3).sample(
        world.space, world.checker, 40, np.random.default_rng(0))
    bridged = Roadmap.from_nodes(world.space, world.planner, nodes, connection_distance=2.5)
    uniform = Roadmap.build(world.space, world.planner, 40, connection_distance=2.5, seed=0)
    assert len(_crossings(uniform)) == 0  # 40 uniform nodes: no edge through the door
    cross = _crossings(bridged)
    assert len(cross) >= 4
    mids = nodes[kind == 1]
    assert len(mids) == 4 and (np.abs(mids[:, 0] - 6.05) < 0.5).all()
    assert ((mids[:, 1] > 2.5) & (mids[:, 1] < 3.5)).all()
    # the flank nodes stand 1 m from the wall on either side: edges that cross the door square
    # on, flank to flank through the gap (2 m) and flank to midpoint (1 m)
    a, b = bridged.nodes[bridged.edges[cross, 0]], bridged.nodes[bridged.edges[cross, 1]]
    d = b - a
    square_on = np.abs(d[:, 1]) < 0.3 * np.abs(d[:, 0])
    assert square_on.sum() >= 4
    assert (np.abs(np.hypot(*d[square_on].T) - 2.0) < 1e-9).sum() >= 2


def test_eval_prm_samplers_default_per_map_size():
    from indoor.evaluation import OFFICE_SAMPLER, SMALL_SAMPLER, sampler_from

    none = Namespace(sampler=None, bridge_share=None)
    assert sampler_from(none, small=True) == SMALL_SAMPLER and SMALL_SAMPLER.kind == "uniform"
    assert sampler_from(none, small=False) == OFFICE_SAMPLER and OFFICE_SAMPLER.kind == "bridge"
    both = Namespace(sampler="bridge", bridge_share=0.2)
    assert sampler_from(both, small=True).bridge_share == 0.2
    assert sampler_from(Namespace(sampler="uniform", bridge_share=None)).kind == "uniform"
    assert sampler_from(Namespace(), small=False) == OFFICE_SAMPLER  # options absent
