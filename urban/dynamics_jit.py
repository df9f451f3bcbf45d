"""A compiled (numba) single-vehicle twin of :func:`urban.dynamics.step`, for simulators that
step one vehicle at a high rate (the SITL's 400 Hz). Same equations, same saturation, same RK4
and projection; ``tests/urban/test_dynamics.py`` checks it against the batched kernel."""

from __future__ import annotations

import math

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


if njit is not None:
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
