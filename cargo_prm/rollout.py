"""PRM-RL's local planner: an edge a -> b is kept when the learned agent, started at a, reaches
b in enough of ``n_rollouts`` noisy rollouts without collision or constraint violation (Faust et
al., 2018). All rollouts of all candidate edges step together: one loop over time, never over
rollouts; robots that finished leave the batch when the simulator can drop them (``select``).

Acceptance. With ``confidence=None`` an edge is kept when its observed success fraction is at
least ``threshold`` (PRM-RL's rule). With ``confidence=c`` it is kept only when the one-sided
Clopper-Pearson lower bound at level ``c`` on its success probability is at least ``threshold``:
an edge whose true success probability is below ``threshold`` is then kept (a false accept)
with probability at most ``1 - c``, whatever the edge. With N rollouts, k successes:
``lower(k, N) = BetaInv(1 - c; k, N - k + 1)``; e.g. N = 30, c = 0.95 keeps an edge for 29/30
or 30/30 successes at threshold 0.85 (bounds 0.851, 0.905) and refuses it for 28/30 (0.803).

Probe first. Refusing an edge needs only ``n - need + 1`` failures (``need`` = fewest successes
the rule keeps), so an edge whose straight segment the checker blocks (the agent would have to
bend around an obstacle, or cannot make it at all) first runs that many of its rollouts (its
probe), in the same batch as all the rollouts of the straight-free edges; edges whose probe
failed entirely are refused there, the others run their remaining rollouts. With keyed
noise a rollout's outcome depends on its key alone, so the verdicts and the kept edges' costs
are those of running all N at once; refused edges (whose ``success_rate`` is only a lower
bound anyway) cost a few rollouts instead of N. Candidate edges that the agent cannot fly at all
(through a wall) are the bulk of a dense roadmap's candidates, so this is most of the saving.

Noise per edge. A simulator that declares ``keyed_noise = True`` takes per-robot noise keys
(:func:`cargo_prm.keyed_noise.edge_keys`: from the seed, the edge's end points and the rollout's
number), so an edge's verdict does not depend on which other edges share its batch. Other
simulators get one generator per chunk of edges (verdicts then depend on the chunking).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from typing import Protocol

import numpy as np

from cargo_prm.collision import CollisionChecker
from cargo_prm.errors import InputError
from cargo_prm.keyed_noise import edge_keys
from cargo_prm.local_planner import EdgeBatch
from cargo_prm.space import Space


class BatchSimulator(Protocol):
    """B robots simulated together (robot side of PRM-RL)."""

    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Place B robots at ``starts`` (B, d) with targets ``goals`` (B, d); returns obs.

        Simulators with ``keyed_noise = True`` also take ``keys=`` (B,) uint64 and draw each
        robot's noise from its key alone. Optional ``select(keep)`` drops robots (indices, in
        order) from the batch."""
        ...

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance all robots: ``obs, done, success, violation`` (done covers time-outs)."""
        ...

    def positions(self) -> np.ndarray:
        """(B, d) configurations now, in the space's frame (for collision checks)."""
        ...

    def elapsed(self) -> np.ndarray:
        """(B,) seconds since reset."""
        ...


class BatchPolicy(Protocol):
    def act(self, obs: np.ndarray) -> np.ndarray:
        """(B, k) observations -> (B, m) actions."""
        ...


def check_rule(n_rollouts: int, threshold: float, confidence: float | None) -> None:
    """Raise :class:`InputError` unless N, the threshold and the confidence level make an
    acceptance rule (the ``--rollouts``, ``--threshold`` and ``--confidence`` options)."""
    if n_rollouts < 1:
        raise InputError(f"--rollouts must be at least 1, got {n_rollouts}")
    if not (0.0 < threshold <= 1.0):
        raise InputError(f"--threshold must lie in (0, 1], got {threshold}")
    if confidence is not None and not (0.5 <= confidence < 1.0):
        raise InputError(f"confidence must lie in [0.5, 1), got {confidence}")


def lower_confidence_bound(successes: np.ndarray, trials: int, confidence: float) -> np.ndarray:
    """One-sided Clopper-Pearson lower bound on a success probability, (m,) -> (m,)."""
    from scipy.stats import beta

    k = np.asarray(successes, dtype=float)
    with np.errstate(invalid="ignore"):
        bound = beta.ppf(1.0 - confidence, k, trials - k + 1.0)
    return np.where(k > 0, np.nan_to_num(bound, nan=0.0), 0.0)


class PolicyRollout:
    """Local planner that validates edges by rolling out a policy.

    Args:
        space, checker: configuration space and collision checker (node sampling and smoothing
            use the checker; every rollout state is checked too unless ``check_states`` is
            False because the simulator reports contacts itself, exactly).
        make_simulator: ``batch -> BatchSimulator`` for that many robots.
        policy: the agent.
        n_rollouts: rollouts per edge.
        threshold: minimum success rate (or its lower confidence bound) to keep an edge.
        max_distance: longest edge offered to the agent (its training range).
        seed: seed of the rollouts' noise; the same seed gives the same verdicts.
        max_batch: robots simulated at once (edges are chunked to respect it).
        confidence: None for the bare fraction rule, else the level of the lower bound.
        check_states: also test every rollout position with ``checker.points_free``.
        progress: called as ``progress(edges_done, edges_in_call)`` after each chunk.
        probe: run each edge's probe rollouts first (see the module docstring; keyed-noise
            simulators only, the verdicts are the same either way).

    Cost of an edge: mean flight time (s) of its successful rollouts. An edge's rollouts stop
    once it has more failures than the rule allows; ``success_rate`` of such a refused edge
    counts its unfinished rollouts as failures (a lower bound). Kept edges ran all rollouts.
    """

    symmetric = False

    def __init__(self, space: Space, checker: CollisionChecker, make_simulator, policy,
                 n_rollouts: int = 20, threshold: float = 0.9, max_distance: float = 15.0,
                 seed: int = 0, max_batch: int = 4096, name: str = "policy",
                 confidence: float | None = None, check_states: bool = True,
                 progress: Callable[[int, int], None] | None = None,
                 probe: bool = True) -> None:
        self.space, self.checker = space, checker
        self.make_simulator, self.policy = make_simulator, policy
        self.n_rollouts, self.threshold = int(n_rollouts), float(threshold)
        self.max_distance, self.seed, self.max_batch = float(max_distance), int(seed), max_batch
        self.name = name
        self.confidence = None if confidence is None else float(confidence)
        self.check_states = bool(check_states)
        self.progress = progress
        self.rollout_steps = 0  # robot-steps simulated so far (for throughput figures)
        self._keyed: bool | None = None  # the simulator takes per-robot noise keys
        self.probe = bool(probe)

    def fingerprint(self) -> str:
        rule = "" if self.confidence is None else f",lcb{self.confidence}"
        text = (f"PolicyRollout({self.name},{self.n_rollouts},{self.threshold},"
                f"{self.max_distance},{self.seed}{rule})|{self.checker.fingerprint()}")
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def accept(self, successes: np.ndarray) -> np.ndarray:
        """bool (m,): keep edges with these success counts out of ``n_rollouts``."""
        successes = np.asarray(successes)
        if self.confidence is None:
            return successes / self.n_rollouts >= self.threshold
        return lower_confidence_bound(successes, self.n_rollouts,
                                      self.confidence) >= self.threshold

    @property
    def batch_edges(self) -> int:
        """Edges per simulated batch: callers (the roadmap) hand edges over in such batches
        so that progress can be shown as they finish."""
        return max(1, self.max_batch // self.n_rollouts)

    def min_successes(self) -> int:
        """Fewest successes out of ``n_rollouts`` that keep an edge (``n + 1``: none do)."""
        ks = np.arange(self.n_rollouts + 1)
        ok = np.flatnonzero(self.accept(ks))
        return int(ok[0]) if ok.size else self.n_rollouts + 1

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        m = len(a)
        wins = np.zeros(m, dtype=np.int64)
        cost = np.full(m, np.inf)
        reach = self.space.distance(a, b) <= self.max_distance
        if self.min_successes() > self.n_rollouts:  # the rule passes no edge: roll nothing
            reach[:] = False  # (else the first failure in a batch would stop all its edges)
        edges = np.flatnonzero(reach)
        per_chunk = max(1, self.max_batch // self.n_rollouts)
        for lo in range(0, edges.size, per_chunk):
            chunk = edges[lo:lo + per_chunk]
            wins[chunk], cost[chunk] = self._roll(a[chunk], b[chunk], lo)
            if self.progress is not None:
                self.progress(len(chunk), m)
        if self.progress is not None and m > edges.size:
            self.progress(m - edges.size, m)
        rate = wins / self.n_rollouts
        ok = reach & self.accept(wins)
        return EdgeBatch(ok=ok, cost=np.where(ok, cost, np.inf), success_rate=rate)

    def _roll(self, a: np.ndarray, b: np.ndarray, salt: int) -> tuple[np.ndarray, np.ndarray]:
        n, m = self.n_rollouts, len(a)
        need = self.min_successes()
        probe = n - need + 1  # this many failures refuse an edge
        if self._keyed is None:
            self._keyed = bool(getattr(self.make_simulator(1), "keyed_noise", False))
        all_rows = np.arange(m * n)  # row r: rollout r % n of edge r // n
        if not (self.probe and self._keyed and 0 < probe < n):
            wins, total_t = self._roll_rollouts(a, b, salt, all_rows, np.zeros(m, np.int64))
        else:
            # edges with a free straight segment are expected to pass: all their rollouts at
            # once; the others (bent or hopeless) run their probe first, in the same batch
            free = getattr(self.checker, "segments_free", None)
            hard = ~free(a, b) if free is not None else np.ones(m, dtype=bool)
            first = all_rows[~hard[all_rows // n] | (all_rows % n < probe)]
            wins, total_t = self._roll_rollouts(a, b, salt, first, np.zeros(m, np.int64))
            rest = np.flatnonzero(hard & (wins > 0))  # a probe with no success refuses
            if rest.size:
                rows = (rest[:, None] * n + np.arange(probe, n)[None, :]).reshape(-1)
                more, more_t = self._roll_rollouts(a, b, salt, rows, probe - wins)
                wins, total_t = wins + more, total_t + more_t
        cost = np.where(wins > 0, total_t / np.maximum(wins, 1), np.inf)
        return wins, cost

    def _roll_rollouts(self, a: np.ndarray, b: np.ndarray, salt: int, rows: np.ndarray,
                       failed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run the rollouts ``rows`` (row r: rollout ``r % N`` of edge ``r // N`` of
        a[i] -> b[i]), each edge having ``failed[i]`` failures already; returns successes
        and summed flight time (s) of the successful ones, per edge."""
        n = self.n_rollouts
        edge_of = rows // n
        starts, goals = a[edge_of], b[edge_of]
        total = len(rows)
        wins, total_t = np.zeros(len(a), np.int64), np.zeros(len(a))
        if total == 0:
            return wins, total_t
        sim = self.make_simulator(total)
        if getattr(sim, "keyed_noise", False):
            keys = edge_keys(self.seed, a, b, n)[rows]
            obs = sim.reset(starts, goals, None, keys=keys)
        else:
            obs = sim.reset(starts, goals, np.random.default_rng([self.seed, salt, len(a)]))
        can_drop = hasattr(sim, "select")
        # an edge is decided as soon as it has more failures than acceptance allows: its
        # other rollouts stop (their outcome cannot change the verdict)
        need = self.min_successes()
        failures = np.asarray(failed, dtype=np.int64).copy()
        alive = np.arange(total)  # robot of each batch row
        finished = np.zeros(total, dtype=bool)
        success = np.zeros(total, dtype=bool)
        t_end = np.zeros(total)
        while alive.size:
            obs, done, ok, bad = sim.step(self.policy.act(obs))
            self.rollout_steps += alive.size
            if self.check_states:
                hit = ~self.checker.points_free(sim.positions())
            else:
                hit = np.zeros(alive.size, dtype=bool)
            live = ~finished[alive]
            win = live & ok & ~hit
            success[alive[win]] = True
            t_end[alive[win]] = sim.elapsed()[win]
            end = live & (done | ok | bad | hit)
            finished[alive[end]] = True
            lost = end & ~win
            if lost.any():
                np.add.at(failures, edge_of[alive[lost]], 1)
                hopeless = failures > n - need
                if hopeless.any():
                    cut = hopeless[edge_of[alive]] & ~finished[alive]
                    finished[alive[cut]] = True
                    end = end | cut
            if can_drop and end.any():
                keep = ~finished[alive]
                sim.select(np.flatnonzero(keep))
                alive, obs = alive[keep], obs[keep]
            elif finished[alive].all():
                break
        np.add.at(wins, edge_of[success], 1)
        np.add.at(total_t, edge_of[success], t_end[success])
        return wins, total_t
