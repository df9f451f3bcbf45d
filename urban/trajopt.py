"""Optimal swing-free point-to-point trajectories by direct collocation (CasADi + IPOPT), and
a tracker that flies them: the quality reference for the learned controller.

The optimal rest-to-rest motion lies in the vertical plane through start and goal, so the
problem is posed there: horizontal coordinate s along the goal's horizontal direction, height
z, swing angle phi of the load in that plane (from the downward vertical, positive towards +s).
Same physics as :mod:`urban.dynamics` (coupled, no drag): with thrust F = M (a + g e_z),

    T = -(m_L / M) q.F + (m_Q m_L L / M) phi'^2,   q = (sin phi, -cos phi)
    dv/dt = (F + T q) / m_Q - g e_z
    phi'' = -(F . t) / (m_Q L),   t = (cos phi, sin phi)
    da/dt = (u - a) / tau

The decision variables are the achieved acceleration a (a state) and its rate, the jerk j
(the control): the command that produces them through the lag is u = a + tau j. Optimising the
smooth a instead of the command keeps the lag's fast dynamics out of the collocation, which is
then accurate at coarse steps. Minimum time T subject to: |u| <= a_max, thrust tilt <= tilt_max,
|j| <= j_max, |phi| <= swing bound (with a margin), cable tension > 0, and arrival at rest (zero
speed, swing, swing rate and acceleration). Trapezoidal collocation on ``intervals`` equal steps
of T / intervals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from cargo_prm.progress import Progress, resolve
from urban.dynamics import QuadLoadParams
from urban.swingfree import POS_SCALE, RATE_SCALE, VEL_SCALE, TaskConfig


@dataclass
class Trajectory:
    """A solved flight: times (N+1,), planar states (N+1, 8), commands u = a + tau j
    (N+1, 2), the 3-D horizontal unit direction, and the solve time (s)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    direction: np.ndarray
    offset: np.ndarray
    solve_s: float
    success: bool

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def sample(self, t: np.ndarray):
        """Reference position (relative to the start), velocity and feed-forward command at
        times ``t`` (clamped to the end), 3-D ENU."""
        t = np.clip(t, 0.0, self.duration)
        cols = [np.interp(t, self.t, self.x[:, k]) for k in (0, 1, 2, 3)]
        u = [np.interp(t, self.t, self.u[:, k]) for k in (0, 1)]
        d = self.direction
        pos = cols[0][:, None] * np.r_[d, 0.0] + cols[1][:, None] * np.r_[0.0, 0.0, 1.0]
        vel = cols[2][:, None] * np.r_[d, 0.0] + cols[3][:, None] * np.r_[0.0, 0.0, 1.0]
        ff = u[0][:, None] * np.r_[d, 0.0] + u[1][:, None] * np.r_[0.0, 0.0, 1.0]
        after = t >= self.duration
        ff[after] = 0.0
        return pos, vel, ff


@dataclass
class SwingFreeOptimizer:
    """Builds the collocation problem once and solves it for each offset."""

    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    swing_bound: float = TaskConfig().swing_bound
    swing_margin: float = 0.6  # use this fraction of the bound, leaving room for noise
    intervals: int = 50
    jerk_max: float = 40.0  # m/s^3
    descent_acc_max: float | None = None  # m/s^2, bound on downward acceleration (None: a_max)

    def __post_init__(self) -> None:
        import casadi as ca

        p, n = self.params, self.intervals
        M, mq, ml, L, g = p.m_total, p.m_quad, p.m_load, p.cable_length, p.g
        opti = ca.Opti()
        X = opti.variable(8, n + 1)  # s, z, vs, vz, phi, dphi, as, az
        U = opti.variable(2, n + 1)  # jerk
        T = opti.variable()
        target = opti.parameter(2)

        def f(x, u):
            phi, dphi, a_s, a_z = x[4], x[5], x[6], x[7]
            fs, fz = M * a_s, M * (a_z + g)
            qs, qz = ca.sin(phi), -ca.cos(phi)
            ts, tz = ca.cos(phi), ca.sin(phi)
            tension = -(ml / M) * (qs * fs + qz * fz) + (mq * ml * L / M) * dphi ** 2
            return ca.vertcat(x[2], x[3], (fs + tension * qs) / mq,
                              (fz + tension * qz) / mq - g, dphi,
                              -(fs * ts + fz * tz) / (mq * L),
                              u[0], u[1]), tension

        h = T / n
        bound = self.swing_margin * self.swing_bound
        for k in range(n):
            fk, tk = f(X[:, k], U[:, k])
            fk1, _ = f(X[:, k + 1], U[:, k + 1])
            opti.subject_to(X[:, k + 1] == X[:, k] + h / 2 * (fk + fk1))
            opti.subject_to(tk >= 0.1 * ml * g)
        for k in range(n + 1):
            cmd = X[6:8, k] + p.tau * U[:, k]
            opti.subject_to(cmd[0] ** 2 + cmd[1] ** 2 <= p.a_max ** 2)
            opti.subject_to(cmd[0] <= (cmd[1] + g) * np.tan(p.tilt_max))
            opti.subject_to(-cmd[0] <= (cmd[1] + g) * np.tan(p.tilt_max))
            opti.subject_to(opti.bounded(-self.jerk_max, U[:, k], self.jerk_max))
            if self.descent_acc_max is not None:  # falling slackens the pendulum's restoring
                opti.subject_to(cmd[1] >= -self.descent_acc_max)
            opti.subject_to(opti.bounded(-bound, X[4, k], bound))
        opti.subject_to(X[:, 0] == 0)
        opti.subject_to(X[0:2, n] == target)
        opti.subject_to(X[2:8, n] == 0)
        opti.subject_to(U[:, n] == 0)
        opti.subject_to(opti.bounded(0.5, T, 60.0))
        smooth = ca.sumsqr(U[:, 1:] - U[:, :-1])
        opti.minimize(T + 1e-4 * smooth)
        opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes",
                                                      "max_iter": 1000, "tol": 1e-6})
        self._opti, self._X, self._U, self._T, self._target = opti, X, U, T, target

    def solve(self, offset: np.ndarray) -> Trajectory:
        """Optimal flight from rest at the origin to rest at ``offset`` (ENU metres)."""
        offset = np.asarray(offset, dtype=float)
        horizontal = np.linalg.norm(offset[:2])
        direction = offset[:2] / horizontal if horizontal > 1e-9 else np.array([1.0, 0.0])
        opti, X, U, T = self._opti, self._X, self._U, self._T
        opti.set_value(self._target, [horizontal, offset[2]])
        # initial guess: a straight line at a third of the acceleration bound
        dist = max(float(np.linalg.norm(offset)), 0.1)
        t_guess = 2.0 * np.sqrt(dist / (0.3 * self.params.a_max)) + 1.0
        frac = np.linspace(0, 1, self.intervals + 1)
        guess = np.zeros((8, self.intervals + 1))
        guess[0], guess[1] = frac * horizontal, frac * offset[2]
        opti.set_initial(X, guess)
        opti.set_initial(U, 0.0)
        opti.set_initial(T, t_guess)
        t0 = time.perf_counter()
        try:
            sol = opti.solve()
            ok = True
            x, u, duration = sol.value(X), sol.value(U), float(sol.value(T))
        except RuntimeError:
            ok = False
            x, u, duration = opti.debug.value(X), opti.debug.value(U), float(opti.debug.value(T))
        elapsed = time.perf_counter() - t0
        t = np.linspace(0.0, duration, self.intervals + 1)
        x, jerk = np.asarray(x).T, np.asarray(u).T
        command = x[:, 6:8] + self.params.tau * jerk
        return Trajectory(t, x, command, direction, offset, elapsed, ok)


class TrajectoryTracker:
    """Flies optimal trajectories: feed-forward command, PD on the position error, and swing
    damping (the pivot moves towards the load's deviation from the reference swing).

    ``reset(index, offsets)`` solves one trajectory per new task (timing each solve);
    ``act(obs)`` then tracks them, one control period per call.
    """

    name = "mpc"

    def __init__(self, batch: int, params: QuadLoadParams | None = None,
                 task: TaskConfig | None = None, kp: float = 1.0, kd: float = 1.6,
                 k_swing: float = 0.8, k_rate: float = 0.15, swing_margin: float = 0.6,
                 descent_acc_max: float | None = None):
        self.params = params or QuadLoadParams()
        self.task = task or TaskConfig()
        # plan within the commands the task lets a controller give
        planning = replace(self.params, a_max=min(self.params.a_max, self.task.action_scale))
        self.optimizer = SwingFreeOptimizer(planning, self.task.swing_bound,
                                            swing_margin=swing_margin,
                                            descent_acc_max=descent_acc_max)
        self.kp, self.kd = kp, kd
        self.k_swing, self.k_rate = k_swing, k_rate
        self.trajectories: list[Trajectory | None] = [None] * batch
        self.time = np.zeros(batch)
        self.solve_times: list[float] = []

    def reset(self, index: np.ndarray | None = None, offsets: np.ndarray | None = None,
              progress: Progress | None = None) -> None:
        """Solve a trajectory for each task ``index[i]`` to ``offsets[i]`` (m, ENU);
        ``progress`` reports the solves."""
        index = np.arange(len(self.trajectories)) if index is None else np.asarray(index)
        with resolve(progress).task(f"{self.name}: solving trajectories", total=len(index),
                                    unit="solves") as task:
            for i, offset in zip(index, offsets, strict=True):
                traj = self.optimizer.solve(offset)
                self.trajectories[i] = traj
                self.solve_times.append(traj.solve_s)
                self.time[i] = 0.0
                task.update(1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        rel = obs[:, 0:3] * POS_SCALE
        vel = obs[:, 3:6] * VEL_SCALE
        q_h, rate_h = obs[:, 6:8], obs[:, 9:11] * RATE_SCALE
        out = np.zeros((len(obs), 3))
        g = self.params.g
        for i, traj in enumerate(self.trajectories):
            t = np.array([self.time[i]])
            pos_ref, vel_ref, ff = traj.sample(t)
            phi = np.interp(np.clip(t, 0, traj.duration), traj.t, traj.x[:, 4])[0]
            q_ref_h = np.sin(phi) * traj.direction
            rel_ref = traj.offset - pos_ref[0]
            out[i] = ff[0] + self.kp * (rel[i] - rel_ref) + self.kd * (vel_ref[0] - vel[i])
            out[i, :2] += g * self.k_swing * (q_h[i] - q_ref_h) + self.k_rate * rate_h[i]
        self.time += self.task.control_dt
        return np.clip(out / self.task.action_scale, -1.0, 1.0)
