"""Receding-horizon linear MPC of the quadrotor with a slung load: one quadratic programme
(OSQP) per flight and control step, re-solved from the measured (noisy) state and warm-started
from the previous step's solution shifted by one step. The quality bar of the swing-free
evaluation (``cargo-prm urban eval-controller --controller mpc``).

Model. :mod:`urban.dynamics` (coupled, with the task's nominal drag, still air, the nominal
0.3 kg load on 0.8 m) linearised about hover, in 13 reduced coordinates (ENU, metres, seconds,
relative to the goal): quadrotor position p (3), velocity v (3), the horizontal components of
the cable direction q_x, q_y (q points from the quadrotor to the load), their rates
dq_x/dt, dq_y/dt, and the achieved acceleration a (3) of the first-order lag
(da/dt = (u - a) / tau). The Jacobian is taken by central differences of
:func:`urban.dynamics.derivatives` and discretised exactly (zero-order hold) over
``model_dt``. About hover the axes decouple: per horizontal axis (x shown)

    dv_x/dt = (M a_x + m_L g q_x) / m_Q + drag,   d2q_x/dt2 = -M (a_x + g q_x) / (m_Q L) + drag

and vertically dv_z/dt = a_z. Small-angle approximation: sin(swing) ~ swing and
cos(swing) ~ 1 in the dynamics (at the 10-degree bound sin differs from the angle by 0.5%,
cos from 1 by 1.5%; ``tests/urban/test_linear_mpc.py`` checks the linear prediction against
the nonlinear model from a swinging, moving start). The swing bound itself needs no
approximation: |(q_x, q_y)| = sin(swing) exactly, and the constraint is the regular octagon
inscribed in the circle of radius sin(``swing_limit``) (8 linear inequalities per step).

The QP, per flight and control step (horizon ``horizon`` steps of ``model_dt``): minimise
sum z_k' Q z_k + u_k' R u_k over the horizon, with the discrete LQR cost-to-go (the Riccati
solution) on the last state, subject to the linear dynamics from the measured state, each
command axis within the task's action range (hard), and, softened by one slack per step
(penalised linearly and quadratically, so that the QP is always feasible after a
disturbance), the swing octagon, the horizontal speed within the cruise speed (an octagon),
the vertical speed within ``vertical_speed_max``, and where the observation reports a band
limit the quadrotor ``band_margin`` under its ceiling and the load (taken as the cable's length
straight below, which over-estimates how low it hangs) ``band_margin`` over its floor. The
first command is flown. Pass-through and at-rest goals have the same cost (the goal at the
origin, at rest): the vehicle reaches a pass-through waypoint's radius braking.

Offset-free action: a disturbance observer estimates an acceleration disturbance d on dv/dt
(wind, drag error, the load and cable the controller does not know) and a bias b of the
achieved acceleration (the actuation bias) from the one-control-step prediction errors of
the velocity and of the achieved acceleration (gains ``observer_gain_v``, ``observer_gain_a``;
bounded); both enter the QP's dynamics as known constant inputs.

What it does not know: the flight's load and cable (``heavy-load``), the wind and gusts other
than through the observer, the actuation noise; it gives no guarantee (the constraints are
softened and the model is nominal). Its figures are measured in the nonlinear simulator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from urban.dynamics import QuadLoadParams, derivatives, hover_state
from urban.swingfree import (
    ACC_SCALE,
    LIMIT_SCALE,
    OBS_EXTRA_DIM,
    POS_SCALE,
    RATE_SCALE,
    VEL_SCALE,
    TaskConfig,
)

NZ, NU = 13, 3  # reduced state, command
BIG = 1e20  # an absent bound (OSQP's infinity is 1e30)
P, V, Q, R, A = slice(0, 3), slice(3, 6), slice(6, 8), slice(8, 10), slice(10, 13)


@dataclass(frozen=True)
class MPCConfig:
    """Horizon, constraints and weights (SI units, radians). Weights are per squared unit of
    the reduced state (m, m/s, cable component, its rate in 1/s, m/s^2) and command (m/s^2)."""

    horizon: int = 30  # model steps
    model_dt: float = 0.1  # s
    swing_limit: float = np.deg2rad(7.5)  # rad: margin under the task's 10-degree bound
    vertical_speed_max: float = 1.5  # m/s
    goal_clip: float | None = 8.0  # m: a farther goal is planned for as if this far (its direction)
    band_margin: float = 0.25  # m
    w_pos: float = 1.0
    w_vel: float = 0.3
    w_swing: float = 300.0
    w_rate: float = 30.0
    w_acc: float = 0.05
    w_input: float = 0.1
    slack_linear: float = 1e3
    slack_quadratic: float = 1e4
    observer_gain_v: float = 0.02
    observer_gain_a: float = 0.05
    disturbance_max: float = 1.5  # m/s^2
    bias_max: float = 0.5  # m/s^2
    eps: float = 1e-3  # OSQP's absolute and relative tolerances
    max_iter: int = 400
    shift_warm_start: bool = True  # warm-start from the shifted plan (else: the last one as is)


def reduced_state(obs: np.ndarray) -> np.ndarray:
    """(B, >=15) observations (:mod:`urban.swingfree`) -> (B, 13) reduced states relative to
    the goal (the layout of the module docstring)."""
    obs = np.asarray(obs, dtype=float)
    z = np.empty((len(obs), NZ))
    z[:, P] = -obs[:, 0:3] * POS_SCALE
    z[:, V] = obs[:, 3:6] * VEL_SCALE
    z[:, Q] = obs[:, 6:8]
    z[:, R] = obs[:, 9:11] * RATE_SCALE
    z[:, A] = obs[:, 12:15] * ACC_SCALE
    return z


def full_state(z: np.ndarray) -> np.ndarray:
    """(B, 13) reduced states -> (B, 15) dynamics states (taut cable: q_z < 0 from |q| = 1,
    dq_z/dt from q . dq/dt = 0, the cable's angular velocity w = q x dq/dt)."""
    z = np.atleast_2d(z)
    s = hover_state(len(z))
    s[:, 0:6] = z[:, 0:6]
    qx, qy = z[:, 6], z[:, 7]
    qz = -np.sqrt(np.maximum(1.0 - qx ** 2 - qy ** 2, 1e-12))
    q = np.c_[qx, qy, qz]
    rate = np.c_[z[:, 8], z[:, 9], -(qx * z[:, 8] + qy * z[:, 9]) / qz]
    s[:, 6:9] = q
    s[:, 9:12] = np.cross(q, rate)
    s[:, 12:15] = z[:, A]
    return s


def _reduced_derivative(z: np.ndarray, u: np.ndarray, d: np.ndarray,
                        params: QuadLoadParams) -> np.ndarray:
    """dz/dt of the nonlinear model in reduced coordinates; ``d`` (B, 3) an acceleration
    added to dv/dt (m/s^2)."""
    s = full_state(z)
    ds, _ = derivatives(s, u, params)
    q, w = s[:, 6:9], s[:, 9:12]
    q_dot = ds[:, 6:9]
    q_ddot = np.cross(ds[:, 9:12], q) + np.cross(w, q_dot)
    out = np.empty_like(z)
    out[:, P] = ds[:, 0:3]
    out[:, V] = ds[:, 3:6] + d
    out[:, Q] = q_dot[:, 0:2]
    out[:, R] = q_ddot[:, 0:2]
    out[:, A] = ds[:, 12:15]
    return out


def linear_model(params: QuadLoadParams, dt: float) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
    """Discrete (zero-order hold over ``dt`` s) linearisation about hover: z+ = A z + B u + E d,
    with ``d`` the acceleration disturbance on dv/dt. Returns (13, 13), (13, 3), (13, 3)."""
    from scipy.linalg import expm

    h = 1e-6
    cols = NZ + 2 * NU
    jac = np.zeros((NZ, cols))
    for j in range(cols):
        e = np.zeros((1, cols))
        e[0, j] = h
        plus = _reduced_derivative(e[:, :NZ], e[:, NZ:NZ + NU], e[:, NZ + NU:], params)
        minus = _reduced_derivative(-e[:, :NZ], -e[:, NZ:NZ + NU], -e[:, NZ + NU:], params)
        jac[:, j] = (plus[0] - minus[0]) / (2 * h)
    block = np.zeros((cols, cols))
    block[:NZ] = jac
    disc = expm(block * dt)
    return disc[:NZ, :NZ], disc[:NZ, NZ:NZ + NU], disc[:NZ, NZ + NU:]


def _octagon(i: int, j: int, slack_col: int, coef: float, ncols: int):
    """Rows (8, ncols) of the octagon inscribed in a circle, on columns i and j, each with
    ``-coef`` times the slack column (row . x <= bound)."""
    c = np.cos(np.pi / 8)
    dirs = [(1, 0, c), (-1, 0, c), (0, 1, c), (0, -1, c), (1, 1, np.sqrt(2) * c),
            (1, -1, np.sqrt(2) * c), (-1, 1, np.sqrt(2) * c), (-1, -1, np.sqrt(2) * c)]
    rows = np.zeros((8, ncols))
    scale = np.zeros(8)
    for r, (a, b, k) in enumerate(dirs):
        rows[r, i], rows[r, j], rows[r, slack_col] = a, b, -coef
        scale[r] = k
    return rows, scale  # bound = radius * scale


@dataclass
class LinearMPC:
    """The controller: ``act(obs (B, 18)) -> (B, 3)`` normalised commands, one QP per flight
    and call. Per-flight state (solver, warm start, observer) is created on the first call and
    on a change of batch size, and forgotten by :meth:`reset`."""

    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    task: TaskConfig = field(default_factory=TaskConfig)
    config: MPCConfig = field(default_factory=MPCConfig)
    name: str = "mpc"
    stats_key: str = "mpc"
    live: np.ndarray | None = None  # (B,) bool: flights still flying (others are not solved)

    def __post_init__(self) -> None:
        import scipy.sparse as sp
        from scipy.linalg import solve_discrete_are

        c, t = self.config, self.task
        p = self.params
        if t.noisy:  # the simulator flies the task's drag: the model knows it (not the wind)
            p = replace(p, drag_quad=t.drag_quad, drag_load=t.drag_load)
        self.model_params = p
        self.A, self.B, self.E = linear_model(p, c.model_dt)
        self.A1, self.B1, self.E1 = linear_model(p, t.control_dt)
        n = c.horizon
        qdiag = np.r_[[c.w_pos] * 3, [c.w_vel] * 3, [c.w_swing] * 2, [c.w_rate] * 2,
                      [c.w_acc] * 3]
        Qm, Rm = np.diag(qdiag), np.eye(NU) * c.w_input
        Pm = solve_discrete_are(self.A, self.B, Qm, Rm)
        self.nx, self.nu_all = NZ * n, NU * n
        self.nvar = self.nx + self.nu_all + n
        zi = lambda k: slice(NZ * (k - 1), NZ * k)  # noqa: E731 (z_k, k = 1..n)
        ui = lambda k: slice(self.nx + NU * k, self.nx + NU * (k + 1))  # noqa: E731 (u_k)
        self._zi, self._ui = zi, ui
        s0 = self.nx + self.nu_all
        diag = np.zeros(self.nvar)
        for k in range(1, n + 1):
            diag[zi(k)] = qdiag
        Pq = sp.lil_matrix((self.nvar, self.nvar))
        Pq[self.nx - NZ:self.nx, self.nx - NZ:self.nx] = Pm
        diag[self.nx - NZ:self.nx] = 0.0
        diag[self.nx:s0] = c.w_input
        diag[s0:] = c.slack_quadratic
        Pq.setdiag(Pq.diagonal() + diag)
        self._P = sp.triu(sp.csc_matrix(2.0 * Pq), format="csc")
        self._q = np.zeros(self.nvar)
        self._q[s0:] = c.slack_linear
        # constraints: dynamics (n NZ rows), then per step k = 1..n: swing (8), speed (8),
        # vertical speed (2), ceiling (1), floor (1), slack >= 0 (1); then inputs (n NU)
        rows, lo, hi = [], [], []
        dyn = sp.lil_matrix((NZ * n, self.nvar))
        for k in range(n):
            dyn[NZ * k:NZ * (k + 1), zi(k + 1)] = np.eye(NZ)
            if k > 0:
                dyn[NZ * k:NZ * (k + 1), zi(k)] = -self.A
            dyn[NZ * k:NZ * (k + 1), ui(k)] = -self.B
        rows.append(dyn.tocsc())
        lo.append(np.zeros(NZ * n))
        hi.append(np.zeros(NZ * n))
        r_swing = np.sin(c.swing_limit)
        per_step = []
        for k in range(1, n + 1):
            base = NZ * (k - 1)
            col = s0 + k - 1
            sw, sw_s = _octagon(base + 6, base + 7, col, 1.0, self.nvar)
            sp_, sp_s = _octagon(base + 3, base + 4, col, 10.0, self.nvar)
            vz = np.zeros((2, self.nvar))
            vz[0, base + 5], vz[1, base + 5] = 1.0, -1.0
            vz[:, col] = -10.0
            band = np.zeros((2, self.nvar))
            band[0, base + 2], band[0, col] = 1.0, -10.0  # p_z - 10 s <= ceiling
            band[1, base + 2], band[1, col] = -1.0, -10.0  # -(p_z) - 10 s <= -floor_z
            slack = np.zeros((1, self.nvar))
            slack[0, col] = 1.0
            block = np.vstack([sw, sp_, vz, band, slack])
            upper = np.r_[r_swing * sw_s, t.cruise_speed * sp_s, [c.vertical_speed_max] * 2,
                          BIG, BIG, BIG]
            lower = np.r_[[-BIG] * 20, 0.0]
            per_step.append(len(block))
            rows.append(sp.csc_matrix(block))
            lo.append(lower)
            hi.append(upper)
        self._band_rows = np.array([NZ * n + (k - 1) * per_step[0] + 18 for k in range(1, n + 1)])
        inputs = sp.lil_matrix((self.nu_all, self.nvar))
        inputs[:, self.nx:s0] = sp.eye(self.nu_all)
        rows.append(inputs.tocsc())
        lo.append(np.full(self.nu_all, -t.action_scale))
        hi.append(np.full(self.nu_all, t.action_scale))
        self._Aq = sp.vstack(rows, format="csc")
        self._l0, self._u0 = np.concatenate(lo), np.concatenate(hi)
        self._solvers: list = []
        self.solve_s: list[float] = []
        self.statuses: dict[str, int] = {}
        self.slack_steps = 0

    # ------------------------------------------------------------------ per-flight state
    def reset(self, index=None, goals=None) -> None:
        """Forget every flight's solver, warm start and observer (``index``, ``goals``: ignored,
        for the evaluation's call)."""
        self._solvers = []

    def _setup(self, b: int) -> None:
        import osqp

        c = self.config
        self._solvers = []
        for _ in range(b):
            solver = osqp.OSQP()
            solver.setup(self._P, self._q, self._Aq, self._l0, self._u0, verbose=False,
                         warm_starting=True, polishing=False, eps_abs=c.eps, eps_rel=c.eps,
                         max_iter=c.max_iter, check_termination=10)
            self._solvers.append(solver)
        self._x = np.zeros((b, self.nvar))
        self._last_z = np.full((b, NZ), np.nan)
        self._last_u = np.zeros((b, NU))
        self._d = np.zeros((b, 3))
        self._b = np.zeros((b, 3))

    def stats(self) -> dict:
        """Solves, mean, 99th-percentile and worst solve time (ms), solves slower than the
        control period, OSQP statuses, solves whose plan needed slack."""
        times = np.asarray(self.solve_s) * 1e3
        return {"solves": int(len(times)),
                "mean_solve_ms": float(times.mean()) if len(times) else None,
                "p99_solve_ms": float(np.percentile(times, 99)) if len(times) else None,
                "max_solve_ms": float(times.max()) if len(times) else None,
                "over_control_period": int((times > self.task.control_dt * 1e3).sum()),
                "statuses": dict(self.statuses), "slack_steps": int(self.slack_steps)}

    # ------------------------------------------------------------------ control
    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, dtype=float))
        b = len(obs)
        if len(self._solvers) != b:
            self._setup(b)
        c, t = self.config, self.task
        z0 = reduced_state(obs)
        self._observe(z0)
        planned = z0.copy()
        if c.goal_clip:
            dist = np.linalg.norm(z0[:, P], axis=1, keepdims=True)
            planned[:, P] *= np.minimum(1.0, c.goal_clip / np.maximum(dist, 1e-9))
        const = self.B @ self._b.T + self.E @ self._d.T  # (NZ, B)
        first = (self.A @ planned.T + const).T  # z_1 - B u_0 = A z_0 + c
        n = c.horizon
        l_dyn = np.tile(const.T, (1, n))
        l_dyn[:, :NZ] = first
        ceiling, floor = self._band(obs, planned)  # in the planned frame
        out = np.zeros((b, NU))
        live = self.live if self.live is not None and len(self.live) == b else np.ones(b, bool)
        for i in np.flatnonzero(live):
            lo, hi = self._l0.copy(), self._u0.copy()
            lo[:NZ * n] = hi[:NZ * n] = l_dyn[i]
            hi[self._band_rows] = min(ceiling[i], BIG)
            hi[self._band_rows + 1] = min(-floor[i], BIG)
            solver = self._solvers[i]
            t0 = time.perf_counter()
            solver.update(l=lo, u=hi)
            if c.shift_warm_start:
                solver.warm_start(x=self._shifted(self._x[i]))
            res = solver.solve(raise_error=False)
            self.solve_s.append(time.perf_counter() - t0)
            status = str(res.info.status)
            self.statuses[status] = self.statuses.get(status, 0) + 1
            x = res.x
            if x is None or not np.all(np.isfinite(x)):
                x = self._shifted(self._x[i])  # the previous plan, one step on
            self._x[i] = x
            if x[self.nx + self.nu_all:].max() > 1e-3:
                self.slack_steps += 1
            out[i] = x[self.nx:self.nx + NU]
        u = np.clip(out, -t.action_scale, t.action_scale)
        self._last_z, self._last_u = z0, u
        return u / t.action_scale

    def _shifted(self, x: np.ndarray) -> np.ndarray:
        """The previous solution one model step on (the last state and command repeated)."""
        n = self.config.horizon
        z = x[:self.nx].reshape(n, NZ)
        u = x[self.nx:self.nx + self.nu_all].reshape(n, NU)
        s = x[self.nx + self.nu_all:]
        return np.concatenate([np.r_[z[1:], z[-1:]].ravel(), np.r_[u[1:], u[-1:]].ravel(),
                               np.r_[s[1:], s[-1:]]])

    def _observe(self, z: np.ndarray) -> None:
        """Update the disturbance and bias estimates from the last step's prediction error."""
        c, t = self.config, self.task
        seen = np.isfinite(self._last_z[:, 0])
        if not seen.any():
            return
        pred = (self.A1 @ self._last_z.T + self.B1 @ (self._last_u + self._b).T
                + self.E1 @ self._d.T).T
        err = z - pred
        lag = 1.0 - np.exp(-t.control_dt / self.model_params.tau)
        d = self._d + c.observer_gain_v * err[:, V] / t.control_dt
        bias = self._b + c.observer_gain_a * err[:, A] / lag
        self._d[seen] = np.clip(d, -c.disturbance_max, c.disturbance_max)[seen]
        self._b[seen] = np.clip(bias, -c.bias_max, c.bias_max)[seen]

    def _band(self, obs: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B,) the highest quadrotor height and the lowest (B,) quadrotor height allowed over
        the horizon, relative to the goal (m; +-inf where the observation shows no limit)."""
        b = len(obs)
        ceiling, floor = np.full(b, np.inf), np.full(b, -np.inf)
        if obs.shape[1] < OBS_EXTRA_DIM:
            return ceiling, floor
        m = self.config.band_margin
        length = self.model_params.cable_length
        head, clear = obs[:, 16], obs[:, 17]
        qz = np.asarray(obs[:, 8], dtype=float)
        limited = head < 1.0
        ceiling[limited] = (z[:, 2] + head * LIMIT_SCALE - m)[limited]
        limited = clear < 1.0
        floor_z = z[:, 2] + length * qz - clear * LIMIT_SCALE  # the load's floor
        floor[limited] = (floor_z + m + length)[limited]  # the load hangs at most L below
        return ceiling, floor
