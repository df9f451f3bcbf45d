"""PRM-RL indoors: the trained diff-drive agent as the roadmap's local planner.

An edge a -> b is kept when the agent, started as the executive hands the edge over
(:class:`indoor.nav_sim.Handover`: up to 0.5 m short of a, approaching it from within 120
degrees of the edge's bearing, moving), reaches b (inside the 0.3 m goal radius) in enough of
``n_rollouts`` noisy rollouts without touching an occupied cell of the raw map with its disc,
within the leg time-out (1.5 d / v_max + 10 s).

Acceptance rule (defaults): N = 30 rollouts per edge, kept when the one-sided 95 %
Clopper-Pearson lower bound on the edge's success probability is at least 0.85, that is 29 or
30 successes out of 30. Meaning: an edge whose true success probability is below 0.85 is
accepted with probability at most 5 % (a false accept); an edge at 0.95 is kept with probability
0.55 and one at 0.99 with 0.96 (binomial tails), so the roadmap keeps mostly very reliable edges.
Every rollout's noise is seeded by the edge (its end points, the seed and the rollout number),
so a verdict does not depend on the batch it was computed in.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

from cargo_prm.errors import InputError
from cargo_prm.rollout import PolicyRollout, check_rule
from cargo_prm.torch_policy import TorchPolicy
from indoor.diffdrive import DiffDriveParams, LidarConfig
from indoor.nav_sim import DiffDriveSim, Handover, NavTask, check_policy_fits
from indoor.world import IndoorWorld

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT_POLICY = POLICY_DIR / "diffdrive_edge"  # trained for PRM-RL edges (--task edges)
ROLLOUT_TASK = NavTask(time_factor=1.5, time_slack=10.0)  # leg time-out of edge rollouts


@dataclass(frozen=True)
class RLPlannerConfig:
    """Settings of the PRM-RL local planner (see the module docstring for their meaning).

    Attributes:
        n_rollouts: rollouts per candidate edge (N).
        threshold: minimum success probability (of its lower confidence bound).
        confidence: level of the one-sided Clopper-Pearson bound; None = bare fraction.
        max_distance: longest edge offered to the agent, m (its training range is 10 m).
        seed: seed of the rollouts' noise.
        max_batch: robots simulated at once.
        handover: the rollouts' start-state distribution (the executive's handover).
    """

    n_rollouts: int = 30
    threshold: float = 0.85
    confidence: float | None = 0.95
    max_distance: float = 10.0
    seed: int = 0
    max_batch: int = 16_384
    handover: Handover = Handover()

    def __post_init__(self) -> None:
        check_rule(self.n_rollouts, self.threshold, self.confidence)


def robot_for(world: IndoorWorld) -> DiffDriveParams:
    """The diff-drive robot whose disc matches the world's inflation radius."""
    if world.robot_radius <= 0:
        raise InputError("the diff-drive robot needs a positive --robot-radius")
    return DiffDriveParams(radius=world.robot_radius)


def load_policy(stem: str | Path | None = None, lidar: LidarConfig | None = None,
                robot: DiffDriveParams | None = None) -> TorchPolicy:
    """Load a diff-drive policy (``<stem>.pt`` + ``.json``), checking it fits this robot
    (``robot``, default :class:`DiffDriveParams`: radius, speed limits, control step) and
    sensor."""
    stem = Path(DEFAULT_POLICY if stem is None else stem)
    policy = TorchPolicy.load(stem, hint="train one with tools/train_diffdrive.py or pass "
                                         "--policy indoor/policies/diffdrive_edge")
    probe = DiffDriveSim([_probe_map()], 1, robot=robot or DiffDriveParams(),
                         lidar=lidar or LidarConfig())
    check_policy_fits(policy.meta, probe)
    weights = (stem.with_suffix("") if stem.suffix in (".pt", ".json") else stem)
    digest = hashlib.sha256(weights.with_suffix(".pt").read_bytes()).hexdigest()[:16]
    policy.name = f"diffdrive:{digest}"
    return policy


def _probe_map():
    import numpy as np

    from indoor.occupancy import OccupancyMap

    return OccupancyMap(np.zeros((2, 2), dtype=bool))


def make_sim_factory(world: IndoorWorld, task: NavTask = ROLLOUT_TASK,
                     lidar: LidarConfig | None = None, noisy: bool = True,
                     handover: Handover | None = None):
    """``batch -> DiffDriveSim`` on the world's raw map with its robot; ``handover``: the
    start-state distribution of keyed (edge rollout) resets."""
    robot, lidar = robot_for(world), lidar or LidarConfig()
    task = replace(task, noisy=noisy)
    return lambda b: DiffDriveSim([world.raw], b, robot, lidar, task, handover)


def make_rl_planner(world: IndoorWorld, policy: TorchPolicy,
                    config: RLPlannerConfig | None = None, progress=None) -> PolicyRollout:
    """The PRM-RL local planner on ``world`` (space and inflated-map checker for sampling)."""
    c = config or RLPlannerConfig()
    return PolicyRollout(world.space, world.checker,
                         make_sim_factory(world, handover=c.handover), policy,
                         n_rollouts=c.n_rollouts, threshold=c.threshold,
                         max_distance=c.max_distance, seed=c.seed, max_batch=c.max_batch,
                         name=f"{policy.name}|{c.handover}", confidence=c.confidence,
                         check_states=False,
                         progress=progress)
