"""Compiled (numba) twins of :func:`urban.dynamics.step`: one vehicle at a high rate
(:func:`step_one`, the SITL's 400 Hz) and a whole batch over a control period's physics steps
(:func:`control_period`, what :class:`urban.swingfree.SwingFreeSim` flies: PRM-RL's rollouts
and every evaluation). Same equations, same saturation, same RK4 and projection, in the same
order of floating-point operations as the numpy kernel; ``tests/urban/test_dynamics.py`` checks
both against it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

from urban.dynamics import QuadLoadParams, hover_state


def _saturate(a, a_max, tilt_max, g):  # pragma: no cover - compiled
    out = a.copy()
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
    if n > a_max:
        out *= a_max / max(n, 1e-12)
    out[2] = max(out[2], -0.9 * g)
    h = math.sqrt(out[0] ** 2 + out[1] ** 2)
    h_max = (out[2] + g) * math.tan(tilt_max)
    if h > h_max:
        scale = h_max / max(h, 1e-12)
        out[0] *= scale
        out[1] *= scale
    return out


def _cross(a, b):  # pragma: no cover - compiled
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _deriv(s, a_sat, p, wind):  # pragma: no cover - compiled
    mq, ml, L, g, tau, kq, kl, coupled = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    M = mq + ml
    v, q, w, a_f = s[3:6], s[6:9], s[9:12], s[12:15]
    q_dot = _cross(w, q)
    v_load = v + L * q_dot
    d_quad = -kq * (v - wind)
    d_load = -kl * (v_load - wind)
    q_dot2 = q_dot[0] ** 2 + q_dot[1] ** 2 + q_dot[2] ** 2
    e3 = np.array([0.0, 0.0, 1.0])
    if coupled > 0.5:
        f_quad = M * (a_f + g * e3) + d_quad
        tension = ((mq * (q[0] * d_load[0] + q[1] * d_load[1] + q[2] * d_load[2])
                    - ml * (q[0] * f_quad[0] + q[1] * f_quad[1] + q[2] * f_quad[2])) / M
                   + (mq * ml * L / M) * q_dot2)
        v_dot = (f_quad + tension * q) / mq - g * e3
        w_dot = _cross(q, d_load / ml - f_quad / mq) / L
    else:
        v_dot = a_f + d_quad / mq
        rel = d_load / ml - g * e3 - v_dot
        w_dot = _cross(q, rel) / L
        tension = ml * (-(q[0] * rel[0] + q[1] * rel[1] + q[2] * rel[2]) + L * q_dot2)
    out = np.empty(15)
    out[0:3] = v
    out[3:6] = v_dot
    out[6:9] = q_dot
    out[9:12] = w_dot
    out[12:15] = (a_sat - a_f) / tau
    return out, tension


def _step(s, a_cmd, p, dt, wind):  # pragma: no cover - compiled
    a_sat = _saturate(a_cmd, p[8], p[9], p[3])
    k1, t1 = _deriv(s, a_sat, p, wind)
    k2, t2 = _deriv(s + 0.5 * dt * k1, a_sat, p, wind)
    k3, t3 = _deriv(s + 0.5 * dt * k2, a_sat, p, wind)
    k4, t4 = _deriv(s + dt * k3, a_sat, p, wind)
    new = s + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    q = new[6:9]
    q /= math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2)
    w = new[9:12]
    w -= (w[0] * q[0] + w[1] * q[1] + w[2] * q[2]) * q
    return new, min(min(t1, t2), min(t3, t4))


def _damping_command(s, a_z, length, damping, limit):  # pragma: no cover - compiled
    q_dot = _cross(s[9:12], s[6:9])
    out = np.empty(3)
    out[0] = max(-limit, min(limit, damping * length * q_dot[0]))
    out[1] = max(-limit, min(limit, damping * length * q_dot[1]))
    out[2] = max(-limit, min(limit, a_z))
    return out


def _forecast_swing(states, commands, p, dt, n_hold, n_steps, damping, limit,
                    stop_above):  # pragma: no cover - compiled
    n = states.shape[0]
    out = np.empty(n)
    wind = np.zeros(3)
    floor = math.cos(stop_above) if stop_above < math.pi else -2.0
    for i in range(n):
        s = states[i].copy()
        lowest = -s[8]
        slack = False
        a_z = max(commands[i, 2], 0.0)
        for k in range(n_steps):
            if k < n_hold:
                cmd = commands[i]
            else:
                cmd = _damping_command(s, a_z, p[2], damping, limit)
            s, tension = _step(s, cmd, p, dt, wind)
            lowest = min(lowest, -s[8])
            slack = slack or tension <= 0.0
            if slack or lowest < floor:
                break
        out[i] = np.inf if slack else math.acos(max(-1.0, min(1.0, lowest)))
    return out


def _period(state, a_cmd, mq_b, ml_b, L_b, g, tau, kq, kl, coupled, a_max, tan_tilt, dt,
            wind, n_sub, cable, ceiling, floor, limited, track, min_tension, slack, lowest,
            band):  # pragma: no cover - compiled
    """``n_sub`` RK4 steps of every robot, in place; scalar locals only (no allocation)."""
    b = state.shape[0]
    record = track.shape[0] > 0
    for i in range(b):
        mq, ml, L = mq_b[i], ml_b[i], L_b[i]
        M = mq + ml
        wx, wy, wz = wind[i, 0], wind[i, 1], wind[i, 2]
        # saturate (urban.dynamics.saturate): norm, no negative thrust, tilt
        ax, ay, az = a_cmd[i, 0], a_cmd[i, 1], a_cmd[i, 2]
        n = math.sqrt(ax * ax + ay * ay + az * az)
        if n > a_max:
            f = a_max / max(n, 1e-12)
            ax, ay, az = ax * f, ay * f, az * f
        az = max(az, -0.9 * g)
        hn = math.sqrt(ax * ax + ay * ay)
        h_max = (az + g) * tan_tilt
        if hn > h_max:
            f = h_max / max(hn, 1e-12)
            ax, ay = ax * f, ay * f
        s = state[i]
        if record:
            track[0, i, :] = s
        x0, x1, x2, x3, x4, x5, x6, x7, x8 = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8]
        x9, x10, x11, x12, x13, x14 = s[9], s[10], s[11], s[12], s[13], s[14]
        for k in range(n_sub):
            # four stages; y = stage state, d = its derivative
            k1 = _rates(x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, ax, ay, az,
                        mq, ml, L, M, g, tau, kq, kl, coupled, wx, wy, wz)
            h = 0.5 * dt
            k2 = _rates(x3 + h * k1[3], x4 + h * k1[4], x5 + h * k1[5], x6 + h * k1[6],
                        x7 + h * k1[7], x8 + h * k1[8], x9 + h * k1[9], x10 + h * k1[10],
                        x11 + h * k1[11], x12 + h * k1[12], x13 + h * k1[13],
                        x14 + h * k1[14], ax, ay, az, mq, ml, L, M, g, tau, kq, kl, coupled,
                        wx, wy, wz)
            k3 = _rates(x3 + h * k2[3], x4 + h * k2[4], x5 + h * k2[5], x6 + h * k2[6],
                        x7 + h * k2[7], x8 + h * k2[8], x9 + h * k2[9], x10 + h * k2[10],
                        x11 + h * k2[11], x12 + h * k2[12], x13 + h * k2[13],
                        x14 + h * k2[14], ax, ay, az, mq, ml, L, M, g, tau, kq, kl, coupled,
                        wx, wy, wz)
            k4 = _rates(x3 + dt * k3[3], x4 + dt * k3[4], x5 + dt * k3[5], x6 + dt * k3[6],
                        x7 + dt * k3[7], x8 + dt * k3[8], x9 + dt * k3[9], x10 + dt * k3[10],
                        x11 + dt * k3[11], x12 + dt * k3[12], x13 + dt * k3[13],
                        x14 + dt * k3[14], ax, ay, az, mq, ml, L, M, g, tau, kq, kl, coupled,
                        wx, wy, wz)
            c = dt / 6.0
            x0 = x0 + c * (((k1[0] + 2 * k2[0]) + 2 * k3[0]) + k4[0])
            x1 = x1 + c * (((k1[1] + 2 * k2[1]) + 2 * k3[1]) + k4[1])
            x2 = x2 + c * (((k1[2] + 2 * k2[2]) + 2 * k3[2]) + k4[2])
            x3 = x3 + c * (((k1[3] + 2 * k2[3]) + 2 * k3[3]) + k4[3])
            x4 = x4 + c * (((k1[4] + 2 * k2[4]) + 2 * k3[4]) + k4[4])
            x5 = x5 + c * (((k1[5] + 2 * k2[5]) + 2 * k3[5]) + k4[5])
            x6 = x6 + c * (((k1[6] + 2 * k2[6]) + 2 * k3[6]) + k4[6])
            x7 = x7 + c * (((k1[7] + 2 * k2[7]) + 2 * k3[7]) + k4[7])
            x8 = x8 + c * (((k1[8] + 2 * k2[8]) + 2 * k3[8]) + k4[8])
            x9 = x9 + c * (((k1[9] + 2 * k2[9]) + 2 * k3[9]) + k4[9])
            x10 = x10 + c * (((k1[10] + 2 * k2[10]) + 2 * k3[10]) + k4[10])
            x11 = x11 + c * (((k1[11] + 2 * k2[11]) + 2 * k3[11]) + k4[11])
            x12 = x12 + c * (((k1[12] + 2 * k2[12]) + 2 * k3[12]) + k4[12])
            x13 = x13 + c * (((k1[13] + 2 * k2[13]) + 2 * k3[13]) + k4[13])
            x14 = x14 + c * (((k1[14] + 2 * k2[14]) + 2 * k3[14]) + k4[14])
            qn = math.sqrt((x6 * x6 + x7 * x7) + x8 * x8)
            x6, x7, x8 = x6 / qn, x7 / qn, x8 / qn
            wq = (x9 * x6 + x10 * x7) + x11 * x8
            x9, x10, x11 = x9 - wq * x6, x10 - wq * x7, x11 - wq * x8
            t = min(min(k1[15], k2[15]), min(k3[15], k4[15]))
            if t <= 0:
                slack[i] = True
            min_tension[i] = min(min_tension[i], t)
            lowest[i] = min(lowest[i], -x8)  # the swing's cosine (swing = arccos(-q_z))
            if limited and ((x2 > ceiling[i]) or (x2 + cable[i] * x8 < floor[i])):
                band[i] = True
            if record:
                r = track[k + 1, i]
                r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7] = x0, x1, x2, x3, x4, x5, x6, x7
                r[8], r[9], r[10], r[11], r[12], r[13], r[14] = x8, x9, x10, x11, x12, x13, x14
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7] = x0, x1, x2, x3, x4, x5, x6, x7
        s[8], s[9], s[10], s[11], s[12], s[13], s[14] = x8, x9, x10, x11, x12, x13, x14


def _rates(v0, v1, v2, q0, q1, q2, w0, w1, w2, f0, f1, f2, ax, ay, az, mq, ml, L, M, g, tau,
           kq, kl, coupled, wx, wy, wz):  # pragma: no cover - compiled
    """:func:`urban.dynamics.derivatives` of one robot as a tuple: 15 rates, then the
    tension (the position's rates are the velocity)."""
    qd0 = w1 * q2 - w2 * q1
    qd1 = w2 * q0 - w0 * q2
    qd2 = w0 * q1 - w1 * q0
    vl0, vl1, vl2 = v0 + L * qd0, v1 + L * qd1, v2 + L * qd2
    dq0, dq1, dq2 = -kq * (v0 - wx), -kq * (v1 - wy), -kq * (v2 - wz)
    dl0, dl1, dl2 = -kl * (vl0 - wx), -kl * (vl1 - wy), -kl * (vl2 - wz)
    qd2s = (qd0 * qd0 + qd1 * qd1) + qd2 * qd2
    if coupled:
        fq0 = M * (f0 + 0.0) + dq0
        fq1 = M * (f1 + 0.0) + dq1
        fq2 = M * (f2 + g) + dq2
        tension = ((mq * ((q0 * dl0 + q1 * dl1) + q2 * dl2)
                    - ml * ((q0 * fq0 + q1 * fq1) + q2 * fq2)) / M
                   + (mq * ml * L / M) * qd2s)
        vd0 = (fq0 + tension * q0) / mq - 0.0
        vd1 = (fq1 + tension * q1) / mq - 0.0
        vd2 = (fq2 + tension * q2) / mq - g
        r0, r1, r2 = dl0 / ml - fq0 / mq, dl1 / ml - fq1 / mq, dl2 / ml - fq2 / mq
    else:
        vd0, vd1, vd2 = f0 + dq0 / mq, f1 + dq1 / mq, f2 + dq2 / mq
        r0 = dl0 / ml - 0.0 - vd0
        r1 = dl1 / ml - 0.0 - vd1
        r2 = dl2 / ml - g - vd2
        tension = ml * (-((q0 * r0 + q1 * r1) + q2 * r2) + L * qd2s)
    wd0 = (q1 * r2 - q2 * r1) / L
    wd1 = (q2 * r0 - q0 * r2) / L
    wd2 = (q0 * r1 - q1 * r0) / L
    return (v0, v1, v2, vd0, vd1, vd2, qd0, qd1, qd2, wd0, wd1, wd2,
            (ax - f0) / tau, (ay - f1) / tau, (az - f2) / tau, tension)


if njit is not None:
    _rates = njit(cache=True, inline="always")(_rates)
    _period = njit(cache=True)(_period)
    _saturate = njit(cache=True)(_saturate)
    _cross = njit(cache=True)(_cross)
    _deriv = njit(cache=True)(_deriv)
    _step = njit(cache=True)(_step)
    _damping_command = njit(cache=True)(_damping_command)
    _forecast_swing = njit(cache=True)(_forecast_swing)


def pack(p: QuadLoadParams) -> np.ndarray:
    """The parameters as the compiled kernel takes them."""
    return np.array([p.m_quad, p.m_load, p.cable_length, p.g, p.tau, p.drag_quad, p.drag_load,
                     1.0 if p.coupled else 0.0, p.a_max, p.tilt_max])


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel now, so that a real-time loop such as
    the simulated autopilot never stalls for seconds on its first flying step."""
    step_one(hover_state(1)[0], np.zeros(3), pack(QuadLoadParams()), 1e-3)


def step_one(state: np.ndarray, a_cmd: np.ndarray, packed: np.ndarray, dt: float,
             wind: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """One RK4 step of one vehicle: (15,) state, (3,) command -> new state, min tension."""
    w = np.zeros(3) if wind is None else np.asarray(wind, dtype=float)
    return _step(np.asarray(state, dtype=float), np.asarray(a_cmd, dtype=float), packed,
                 float(dt), w)


def forecast_swing(states: np.ndarray, commands: np.ndarray, packed: np.ndarray, dt: float,
                   n_hold: int, n_steps: int, damping: float,
                   command_limit: float = np.inf, stop_above: float = np.inf) -> np.ndarray:
    """Largest swing angle (radians; inf where the cable goes slack) that each of the (N, 15)
    states reaches over ``n_steps`` RK4 steps of ``dt`` seconds in still air, when its (N, 3)
    commanded acceleration (ENU, m/s^2) is held for the first ``n_hold`` steps and
    :func:`urban.shield.recovery_command` (with the command's climb, never a downward
    acceleration; each axis clipped to +-``command_limit`` m/s^2, as the shield can command
    it) flies the rest. With ``n_hold == n_steps`` it is the command held throughout. A
    forecast stops as soon as the swing passes ``stop_above`` (radians), and then reports the
    swing reached so far (a value above ``stop_above``, not the forecast's maximum): enough to
    tell safe from unsafe."""
    return _forecast_swing(np.ascontiguousarray(states, dtype=float),
                           np.ascontiguousarray(commands, dtype=float), packed, float(dt),
                           int(n_hold), int(n_steps), float(damping), float(command_limit),
                           float(stop_above))


@dataclass
class PeriodResult:
    """What one control period's physics steps saw, per robot: the smallest cable tension
    (N), a slack cable at any stage (tension <= 0), the largest swing angle (radians) at any
    physics step, and the quadrotor over its ceiling or the load under its floor."""

    min_tension: np.ndarray
    slack: np.ndarray
    swing: np.ndarray
    band: np.ndarray


def control_period(state: np.ndarray, a_cmd: np.ndarray, p: QuadLoadParams, dt: float,
                   n_steps: int, wind: np.ndarray | None = None,
                   cable: np.ndarray | None = None, ceiling: np.ndarray | None = None,
                   floor: np.ndarray | None = None,
                   track: np.ndarray | None = None) -> tuple[np.ndarray, PeriodResult]:
    """``n_steps`` RK4 steps of ``dt`` s of all B robots under the held (B, 3) commands
    ``a_cmd`` (ENU, m/s^2, saturated here as :func:`urban.dynamics.saturate` does) and the
    (B, 3) ``wind`` (m/s; None: still air). ``p``'s masses and cable length may be (B,)
    arrays. ``cable`` (B,), ``ceiling`` and ``floor`` (B,), scene ENU m: with both limits
    given, the band is checked at every physics step (the quadrotor's height against the
    ceiling, the load's (``cable`` below it along q) against the floor). ``track``
    ((n_steps + 1, B, 15), optional): filled with the states, the starting one first.

    Returns the new (B, 15) state (a new array) and the :class:`PeriodResult`. The result is
    that of ``n_steps`` calls of :func:`urban.dynamics.step` (tested to 1e-12)."""
    new = np.array(state, dtype=float, order="C", copy=True)
    b = len(new)
    a = np.ascontiguousarray(a_cmd, dtype=float).reshape(b, 3)
    w = np.zeros((b, 3)) if wind is None else np.ascontiguousarray(
        np.broadcast_to(wind, (b, 3)), dtype=float)

    def per_robot(value) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (b,)))

    limited = ceiling is not None and floor is not None
    inf = np.full(b, np.inf)
    min_tension, lowest = np.full(b, np.inf), np.full(b, np.inf)
    slack, band = np.zeros(b, dtype=bool), np.zeros(b, dtype=bool)
    _period(new, a, per_robot(p.m_quad), per_robot(p.m_load), per_robot(p.cable_length),
            float(p.g), float(p.tau), float(p.drag_quad), float(p.drag_load), bool(p.coupled),
            float(p.a_max), float(np.tan(p.tilt_max)), float(dt), w, int(n_steps),
            per_robot(p.cable_length if cable is None else cable),
            per_robot(ceiling) if limited else inf, per_robot(floor) if limited else -inf,
            limited, np.empty((0, b, 15)) if track is None else track,
            min_tension, slack, lowest, band)
    # the largest swing is the arccos of the lowest cosine (arccos decreases): numpy's arccos,
    # as urban.dynamics.swing_angle takes it at every step
    out = PeriodResult(min_tension, slack, np.arccos(np.clip(lowest, -1.0, 1.0)), band)
    return new, out
