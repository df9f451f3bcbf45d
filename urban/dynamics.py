r"""Quadrotor carrying a cable-suspended point-mass load: a batched RK4 kernel.

Model (Sreenath, Lee and Kumar, 2013, point-mass load on a rigid, massless, taut cable), with
the quadrotor reduced to a point mass that tracks a commanded acceleration. Frame: ENU, z up,
metres, seconds, kilograms. ``q`` is the cable's unit vector from the quadrotor to the load;
swing angle = arccos(-q_z).

State (n = 15), per robot: quadrotor position x_Q (3), velocity v_Q (3), cable direction q (3),
cable angular velocity w (3, w . q = 0), and the achieved acceleration command a_f (3).

Inputs: commanded acceleration a_c (3). It is bounded (norm <= a_max; the thrust direction
a + g e3 tilted at most tilt_max from vertical; no negative thrust) and tracked through a
first-order lag:  da_f/dt = (sat(a_c) - a_f) / tau.

Thrust: the autopilot knows the payload, so the thrust force is F = (m_Q + m_L) (a_f + g e3):
with the load at rest below, the whole system accelerates at a_f. Drag (optional, linear): on
the quadrotor D_Q = -k_Q (v_Q - wind), on the load D_L = -k_L (v_L - wind), with
v_L = v_Q + L (w x q). Forces other than gravity and cable tension: F_Q = F + D_Q, F_L = D_L.

Equations (M = m_Q + m_L, T = cable tension, pulling the quadrotor along +q):

    m_Q dv_Q/dt = F_Q - m_Q g e3 + T q
    m_L (dv_Q/dt + L q'') = F_L - m_L g e3 - T q
    T = (m_Q q.F_L - m_L q.F_Q) / M + (m_Q m_L L / M) |q'|^2
    dw/dt = q x (F_L / m_L - F_Q / m_Q) / L
    dq/dt = w x q

With ``coupled=False`` the cable's pull on the quadrotor is ignored: dv_Q/dt = a_f + D_Q/m_Q
(a perfectly stiff position loop) and the load swings under that prescribed pivot acceleration
A:  dw/dt = q x (F_L / m_L - g e3 - A) / L,  T = q.F_L - m_L g q_z - m_L q.A + m_L L |q'|^2.

A taut cable needs T > 0; :func:`step` returns the tension so that callers detect and report a
slack cable instead of integrating a model that no longer holds. After each RK4 step q is
renormalised and w projected onto the plane normal to q (both exact for the true solution).

The step ``dt`` is chosen by a convergence test (``tests/urban/test_dynamics.py``): over an
aggressive 5 s flight (commands jumping every 0.5 s across the whole acceleration range) RK4 at
5 ms stays within 1e-6 of a run at 0.625 ms (measured 1.7e-7), and 10 ms does not (2.7e-6), so
5 ms is the largest power-of-two step within tolerance; errors fall 16-fold per
halving, as fourth order should. Simulators that need a faster loop (the SITL's 400 Hz) use
smaller steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_STATE = 15
G = 9.81
E3 = np.array([0.0, 0.0, 1.0])
POS, VEL, CABLE, OMEGA, ACC = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
DEFAULT_DT = 0.005  # s, from the convergence test


@dataclass(frozen=True)
class QuadLoadParams:
    """Physical parameters (SI units). Defaults: a 1.2 kg quadrotor with a 0.3 kg parcel on a
    0.8 m cable, in the range of the slung-load literature (1-1.5 kg, 0.2-0.5 kg, 0.6-1 m)."""

    m_quad: float = 1.2  # kg
    m_load: float = 0.3  # kg
    cable_length: float = 0.8  # m
    g: float = G  # m/s^2
    tau: float = 0.08  # s, first-order lag of the acceleration loop
    a_max: float = 6.0  # m/s^2, bound on the commanded acceleration's norm
    tilt_max: float = np.deg2rad(35.0)  # rad, bound on the thrust direction's tilt
    drag_quad: float = 0.0  # kg/s, linear drag coefficient of the quadrotor
    drag_load: float = 0.0  # kg/s, linear drag coefficient of the load
    coupled: bool = True  # include the cable's pull on the quadrotor
    # m_quad, m_load and cable_length may also be (B,) arrays: one value per robot of a batch
    # (the task distribution's load and cable ranges); the kernel broadcasts them.

    @property
    def m_total(self) -> float:
        return self.m_quad + self.m_load


def saturate(a_cmd: np.ndarray, p: QuadLoadParams) -> np.ndarray:
    """(B, 3) commanded accelerations -> the achievable ones: norm <= a_max, thrust tilt <=
    tilt_max, thrust never negative."""
    a = np.asarray(a_cmd, dtype=float)
    norm = np.linalg.norm(a, axis=-1, keepdims=True)
    a = np.where(norm > p.a_max, a * (p.a_max / np.maximum(norm, 1e-12)), a)
    az = np.maximum(a[..., 2], -0.9 * p.g)
    h = a[..., :2]
    h_norm = np.linalg.norm(h, axis=-1, keepdims=True)
    h_max = ((az + p.g) * np.tan(p.tilt_max))[..., None]
    h = np.where(h_norm > h_max, h * (h_max / np.maximum(h_norm, 1e-12)), h)
    return np.concatenate([h, az[..., None]], axis=-1)


def hover_state(batch: int, position: np.ndarray | None = None) -> np.ndarray:
    """(B, 15) states at rest with the load straight below."""
    s = np.zeros((batch, N_STATE))
    if position is not None:
        s[:, POS] = position
    s[:, CABLE] = -E3
    return s


def swing_angle(state: np.ndarray) -> np.ndarray:
    """(B,) angle between the cable and the downward vertical, radians."""
    return np.arccos(np.clip(-state[..., 8], -1.0, 1.0))


def load_position(state: np.ndarray, p: QuadLoadParams) -> np.ndarray:
    return state[..., POS] + _column(p.cable_length) * state[..., CABLE]


def load_velocity(state: np.ndarray, p: QuadLoadParams) -> np.ndarray:
    return state[..., VEL] + _column(p.cable_length) * np.cross(state[..., OMEGA],
                                                                state[..., CABLE])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (B, 3) arrays (much cheaper than np.cross for small B)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def derivatives(state: np.ndarray, a_sat: np.ndarray, p: QuadLoadParams,
                wind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Time derivative (B, 15) of the state and the cable tension (B,), newtons."""
    v, q, w, a_f = state[:, VEL], state[:, CABLE], state[:, OMEGA], state[:, ACC]
    # per-robot masses and cable lengths ((B,) arrays) broadcast as columns against (B, 3)
    L, mq, ml = _column(p.cable_length), _column(p.m_quad), _column(p.m_load)
    M = mq + ml
    q_dot = _cross(w, q)
    v_load = v + L * q_dot
    air = 0.0 if wind is None else wind
    d_quad = -p.drag_quad * (v - air)
    d_load = -p.drag_load * (v_load - air)
    q_dot2 = np.sum(q_dot * q_dot, axis=1, keepdims=True)
    if p.coupled:
        f_quad = M * (a_f + p.g * E3) + d_quad
        tension = ((mq * np.sum(q * d_load, axis=1, keepdims=True)
                    - ml * np.sum(q * f_quad, axis=1, keepdims=True)) / M
                   + (mq * ml * L / M) * q_dot2)
        v_dot = (f_quad + tension * q) / mq - p.g * E3
        w_dot = _cross(q, d_load / ml - f_quad / mq) / L
    else:
        v_dot = a_f + d_quad / mq
        rel = d_load / ml - p.g * E3 - v_dot
        w_dot = _cross(q, rel) / L
        tension = ml * (-np.sum(q * rel, axis=1, keepdims=True) + L * q_dot2)
    out = np.empty_like(state)
    out[:, POS] = v
    out[:, VEL] = v_dot
    out[:, CABLE] = q_dot
    out[:, OMEGA] = w_dot
    out[:, ACC] = (a_sat - a_f) / p.tau
    return out, tension[:, 0]


def _column(value):
    """A scalar parameter as is, a per-robot (B,) array as a (B, 1) column."""
    return value if np.ndim(value) == 0 else np.reshape(value, (-1, 1))


def step(state: np.ndarray, a_cmd: np.ndarray, p: QuadLoadParams, dt: float = DEFAULT_DT,
         wind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of all B robots: returns the new (B, 15) state and the smallest cable
    tension (B,) seen at the four stages (negative: the cable went slack)."""
    a_sat = saturate(a_cmd, p)
    k1, t1 = derivatives(state, a_sat, p, wind)
    k2, t2 = derivatives(state + 0.5 * dt * k1, a_sat, p, wind)
    k3, t3 = derivatives(state + 0.5 * dt * k2, a_sat, p, wind)
    k4, t4 = derivatives(state + dt * k3, a_sat, p, wind)
    new = state + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    q = new[:, CABLE]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = new[:, OMEGA]
    w -= np.sum(w * q, axis=1, keepdims=True) * q
    return new, np.minimum(np.minimum(t1, t2), np.minimum(t3, t4))


def rollout(state: np.ndarray, a_cmd: np.ndarray, p: QuadLoadParams, duration: float,
            dt: float = DEFAULT_DT) -> tuple[np.ndarray, np.ndarray]:
    """Hold ``a_cmd`` (B, 3) for ``duration`` seconds; returns the (steps + 1, B, 15) states
    and (steps, B) tensions."""
    steps = int(round(duration / dt))
    states = np.empty((steps + 1,) + state.shape)
    tensions = np.empty((steps, len(state)))
    states[0] = state
    for i in range(steps):
        states[i + 1], tensions[i] = step(states[i], a_cmd, p, dt)
    return states, tensions


def energy(state: np.ndarray, p: QuadLoadParams, force: np.ndarray | None = None) -> np.ndarray:
    """Kinetic + gravitational energy (J) of quadrotor and load, minus the work potential of a
    constant external force on the quadrotor (``force``, N; e.g. hover thrust)."""
    v_l = load_velocity(state, p)
    x_l = load_position(state, p)
    e = (0.5 * p.m_quad * np.sum(state[:, VEL] ** 2, axis=1) + 0.5 * p.m_load *
         np.sum(v_l ** 2, axis=1) + p.g * (p.m_quad * state[:, 2] + p.m_load * x_l[:, 2]))
    if force is not None:
        e -= np.sum(force * state[:, POS], axis=1)
    return e
