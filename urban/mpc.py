"""Minimum-time swing-free plans in 3-D (CasADi + IPOPT): the time reference of the
evaluation, with the full swing bound.

The plan is posed on the full model of :mod:`urban.dynamics` (coupled, no drag, still air)
with the achieved acceleration a as a state and its rate, the jerk j, as the control (the
command that produces it through the lag is u = a + tau j), so the lag's fast dynamics stay out
of the collocation. State (15, ENU, relative to the goal): position, velocity, cable direction
q, cable angular velocity w, achieved acceleration a:

    dq/dt = w x q,  F = M (a + g e3),  T = -(m_L / M) q.F + (m_Q m_L L / M) |dq/dt|^2
    dv/dt = (F + T q) / m_Q - g e3,  dw/dt = -q x F / (m_Q L),  da/dt = j

Minimum time T subject to: each command axis within the task's action range and |u| <= a_max,
thrust tilt <= tilt_max, |j| <= j_max, the swing under ``swing_fraction`` of the task's bound
(1.0: the full bound) at every node, cable tension >= 0.1 m_L g, the quadrotor under its ceiling
and the load over its floor, and the arrival: at rest (position at the goal, zero velocity,
cable rate and acceleration, cable vertical) or pass-through (within 70% of the waypoint
radius at most at the cruise speed). Trapezoidal collocation on ``intervals`` equal steps of
T / intervals; the load's mass and the cable's length are parameters of the problem (the
reference knows each flight's).

Limits, measured: from rest IPOPT converges in about 30-50 iterations (0.5-1.5 s here, on a
shared core); from a moving start with a swinging load (the ``moving-start`` condition) it did
not converge within 500 iterations on any of the tasks tried, from a straight-line guess or
from a guess flown by a swing-damped PD law, so :func:`reference_times` gives no reference
there. A receding-horizon MPC built on this planner (re-planning every 0.25 s from the
measured state, warm-started from the shifted previous plan) failed the same way on its first
re-plan (IPOPT's iteration limit) and is not part of the product; the receding-horizon
controller of the evaluation is the linear MPC of :mod:`urban.linear_mpc` (a QP per control
step, which converges from any start).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from cargo_prm.progress import Progress, resolve
from urban.dynamics import QuadLoadParams
from urban.swingfree import TaskConfig

FAR = 1e4  # m: an absent ceiling or floor
REFERENCE_TASKS = 100  # tasks per condition that get a reference plan


@dataclass
class Plan:
    """A solved plan: times (N+1,), states (N+1, 15) relative to the goal, commands
    u = a + tau j (N+1, 3), jerks (N+1, 3), solve time (s), whether IPOPT converged."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    j: np.ndarray
    solve_s: float
    success: bool

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def command(self, elapsed: float) -> np.ndarray:
        """(3,) planned command (m/s^2, ENU) ``elapsed`` seconds after the plan's start
        (zero-order hold of the node in force)."""
        k = int(np.clip(np.searchsorted(self.t, elapsed, side="right") - 1, 0, len(self.t) - 1))
        return self.u[k]


@dataclass
class MinTimePlanner:
    """Builds the collocation problem once per arrival kind and solves it per start state."""

    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    task: TaskConfig = field(default_factory=TaskConfig)
    intervals: int = 50
    swing_fraction: float = 1.0  # of the task's swing bound
    jerk_max: float = 40.0  # m/s^3
    max_iter: int = 500

    def __post_init__(self) -> None:
        self._problems = {kind: self._build(kind) for kind in ("rest", "pass")}

    def _build(self, kind: str):
        import casadi as ca

        p, c, n = self.params, self.task, self.intervals
        mq, g, tau = p.m_quad, p.g, p.tau
        opti = ca.Opti()
        X = opti.variable(15, n + 1)
        J = opti.variable(3, n + 1)
        T = opti.variable()
        x0 = opti.parameter(15)
        ml = opti.parameter()
        L = opti.parameter()
        ceiling = opti.parameter()
        floor = opti.parameter()
        M = mq + ml

        def f(x, j):
            v, q, w, a = x[3:6], x[6:9], x[9:12], x[12:15]
            q_dot = ca.cross(w, q)
            F = M * (a + ca.vertcat(0, 0, g))
            tension = -(ml / M) * ca.dot(q, F) + (mq * ml * L / M) * ca.dot(q_dot, q_dot)
            v_dot = (F + tension * q) / mq - ca.vertcat(0, 0, g)
            w_dot = -ca.cross(q, F) / (mq * L)
            return ca.vertcat(v, v_dot, q_dot, w_dot, j), tension

        h = T / n
        cos_bound = np.cos(self.swing_fraction * c.swing_bound)
        a_lim = min(p.a_max, np.sqrt(3) * c.action_scale)
        for k in range(n):
            fk, tk = f(X[:, k], J[:, k])
            fk1, _ = f(X[:, k + 1], J[:, k + 1])
            opti.subject_to(X[:, k + 1] == X[:, k] + h / 2 * (fk + fk1))
            opti.subject_to(tk >= 0.1 * ml * g)
        for k in range(1, n + 1):
            q = X[6:9, k]
            opti.subject_to(-q[2] >= cos_bound * ca.sqrt(ca.dot(q, q) + 1e-12))
            opti.subject_to(X[2, k] <= ceiling)
            opti.subject_to(X[2, k] + L * q[2] >= floor)
        for k in range(n + 1):
            u = X[12:15, k] + tau * J[:, k]
            opti.subject_to(opti.bounded(-c.action_scale, u, c.action_scale))
            opti.subject_to(ca.dot(u, u) <= a_lim ** 2)
            opti.subject_to(u[0] ** 2 + u[1] ** 2 <= ((u[2] + g) * np.tan(p.tilt_max)) ** 2)
            opti.subject_to(u[2] + g >= 0.1 * g)
            opti.subject_to(opti.bounded(-self.jerk_max, J[:, k], self.jerk_max))
        opti.subject_to(X[:, 0] == x0)
        end = X[:, n]
        if kind == "rest":
            opti.subject_to(end[0:6] == 0)
            opti.subject_to(end[6:8] == 0)
            opti.subject_to(end[9:15] == 0)
            opti.subject_to(J[:, n] == 0)
        else:
            r = 0.7 * c.pass_radius
            opti.subject_to(ca.dot(end[0:3], end[0:3]) <= r ** 2)
            opti.subject_to(ca.dot(end[3:6], end[3:6]) <= c.cruise_speed ** 2)
        opti.subject_to(opti.bounded(0.2, T, 4.0 * c.time_limit))
        opti.minimize(T + 1e-4 * ca.sumsqr(J[:, 1:] - J[:, :-1]))
        opti.solver("ipopt", {"print_time": False, "expand": True},
                    {"print_level": 0, "sb": "yes", "max_iter": self.max_iter, "tol": 1e-6})
        return opti, X, J, T, (x0, ml, L, ceiling, floor)

    def solve(self, x0: np.ndarray, pass_through: bool = False, ceiling: float = np.inf,
              floor: float = -np.inf, m_load: float | None = None,
              cable: float | None = None, warm: Plan | None = None,
              elapsed: float = 0.0) -> Plan:
        """Plan from ``x0`` (15,), relative to the goal (ENU, m); ceiling and floor relative to
        the goal's height; ``warm``: a previous plan, ``elapsed`` seconds old, to start from."""
        opti, X, J, T, (px0, pml, pL, pc, pf) = self._problems["pass" if pass_through
                                                               else "rest"]
        p, n = self.params, self.intervals
        x0 = np.asarray(x0, dtype=float)
        opti.set_value(px0, x0)
        opti.set_value(pml, p.m_load if m_load is None else m_load)
        opti.set_value(pL, p.cable_length if cable is None else cable)
        opti.set_value(pc, ceiling if np.isfinite(ceiling) else FAR)
        opti.set_value(pf, floor if np.isfinite(floor) else -FAR)
        if warm is not None and warm.duration - elapsed > 0.3:
            duration = warm.duration - elapsed
            times = elapsed + np.linspace(0.0, duration, n + 1)
            guess = np.stack([np.interp(times, warm.t, warm.x[:, k]) for k in range(15)])
            jerk = np.stack([np.interp(times, warm.t, warm.j[:, k]) for k in range(3)])
            guess[:, 0] = x0
        else:
            dist = max(float(np.linalg.norm(x0[0:3])), 0.1)
            duration = 2.0 * np.sqrt(dist / (0.3 * self.task.action_scale)) + 1.0
            frac = np.linspace(1.0, 0.0, n + 1)
            guess = np.zeros((15, n + 1))
            guess[0:3] = x0[0:3, None] * frac
            guess[8] = -1.0
            guess[:, 0] = x0
            jerk = np.zeros((3, n + 1))
        opti.set_initial(X, guess)
        opti.set_initial(J, jerk)
        opti.set_initial(T, duration)
        t0 = time.perf_counter()
        try:
            sol = opti.solve()
            ok, x, j, dur = True, sol.value(X), sol.value(J), float(sol.value(T))
        except RuntimeError:
            ok = False
            x, j, dur = opti.debug.value(X), opti.debug.value(J), float(opti.debug.value(T))
        elapsed_s = time.perf_counter() - t0
        x, j = np.asarray(x).T, np.asarray(j).T
        return Plan(np.linspace(0.0, dur, n + 1), x, x[:, 12:15] + p.tau * j, j, elapsed_s, ok)


def reference_times(tasks, task: TaskConfig, params: QuadLoadParams,
                    progress: Progress | None = None, intervals: int | None = None) -> np.ndarray:
    """(n,) minimum times (s) of ``tasks`` (:class:`urban.swingfree.Tasks`) under the full swing
    bound, each with its own load and cable (still air, nominal model otherwise); NaN where
    IPOPT found no plan and for flights that do not start at rest (see the module's limits)."""
    from urban.dynamics import hover_state

    planner = MinTimePlanner(params, task, intervals or _intervals(task))
    out = np.full(len(tasks), np.nan)
    at_rest = np.all(np.isclose(tasks.states, hover_state(len(tasks))), axis=1)
    with resolve(progress).task("reference: CasADi plans", total=len(tasks),
                                unit="solves") as bar:
        for i in range(len(tasks)):
            if not at_rest[i]:
                bar.update(1)
                continue
            x0 = tasks.states[i].copy()
            x0[0:3] -= tasks.goals[i]
            plan = planner.solve(x0, bool(tasks.pass_through[i]),
                                 tasks.ceiling[i] - tasks.goals[i, 2],
                                 tasks.floor[i] - tasks.goals[i, 2],
                                 None if np.isnan(tasks.load[i]) else tasks.load[i],
                                 None if np.isnan(tasks.cable[i]) else tasks.cable[i])
            if plan.success:
                out[i] = plan.duration
            bar.update(1)
    return out


def _intervals(task: TaskConfig) -> int:
    """Collocation intervals: about 0.2 s each over a typical flight of the task's hops."""
    return 50 if task.max_distance <= 20.0 else 100
