"""Constant turn rate and acceleration (CTRA) kinematics, vectorized (issue 5, item 2).

State vector, last axis of size 6 (:data:`STATE`): ENU east ``x`` [m], north ``y`` [m],
heading ``theta`` [rad, clockwise from north], speed ``v`` [m/s], yaw rate ``omega``
[rad/s, clockwise positive] and longitudinal acceleration ``a`` [m/s^2]. In ENU the
velocity is ``(v sin theta, v cos theta)``. Over a step ``T`` the heading turns by
``omega T`` and the speed changes by ``a T``; the position moves by the exact integrals

    dx = v S0 + a S1,   dy = v C0 + a C1,   Sk = int_0^T tau^k sin(theta + omega tau) dtau

(Ck with cos), in closed form, or by their Taylor series in ``omega T`` (to the 3rd order)
where ``|omega T| < 1e-2`` and the closed form would cancel. A braking vehicle stops: when
``a < 0`` would make the speed negative within ``T`` the motion ends at the stop time
(speed 0, heading frozen), so a long gap never drives the vehicle backwards.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STATE", "predict_mean", "predict_with_jacobian", "moving_time"]

STATE = ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "a_mps2")
"""Names of the state components, in order."""

_SMALL = 1e-2  # |omega T| below which the Taylor series is used


def moving_time(v: np.ndarray, a: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Time [s] the vehicle keeps moving within ``dt`` [s]: ``dt``, or the stop time
    ``-v / a`` when braking (``a < 0``) stops it earlier (0 when already stopped)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        stop = np.where(a < 0, -v / a, np.inf)
    return np.clip(np.minimum(dt, stop), 0.0, None)


def _integrals(theta, omega, t, order):
    """(S_k, C_k) for k = 0..order: int_0^t tau^k sin / cos(theta + omega tau) dtau."""
    s0, c0 = np.sin(theta), np.cos(theta)
    u = omega * t
    small = np.abs(u) < _SMALL
    w = np.where(small, 1.0, omega)
    th1 = theta + u
    s1, c1 = np.sin(th1), np.cos(th1)
    big_s = [(c0 - c1) / w]
    big_c = [(s1 - s0) / w]
    for k in range(1, order + 1):
        tk = t ** k
        sk = (-tk * c1 + k * big_c[k - 1]) / w
        ck = (tk * s1 - k * big_s[k - 1]) / w
        big_s.append(sk)
        big_c.append(ck)
    out_s, out_c = [], []
    w2, w3 = omega * omega / 2.0, omega ** 3 / 6.0
    for k in range(order + 1):
        p1, p2, p3, p4 = (t ** (k + n) / (k + n) for n in (1, 2, 3, 4))
        ts = s0 * p1 + omega * c0 * p2 - w2 * s0 * p3 - w3 * c0 * p4
        tc = c0 * p1 - omega * s0 * p2 - w2 * c0 * p3 + w3 * s0 * p4
        out_s.append(np.where(small, ts, big_s[k]))
        out_c.append(np.where(small, tc, big_c[k]))
    return out_s, out_c


def predict_mean(state: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """The CTRA state ``dt`` [s] later.

    Args:
        state: (..., 6) states (:data:`STATE`).
        dt: (...) non-negative time steps [s], broadcastable against ``state[..., 0]``.

    Returns:
        (..., 6) predicted states (heading not wrapped).
    """
    x, y, th, v, om, a = np.moveaxis(state, -1, 0)
    t = moving_time(v, a, dt)
    (s0, s1), (c0, c1) = _integrals(th, om, t, 1)
    return np.stack([x + v * s0 + a * s1, y + v * c0 + a * c1, th + om * t, v + a * t,
                     np.broadcast_to(om, t.shape), np.broadcast_to(a, t.shape)], axis=-1)


def predict_with_jacobian(state: np.ndarray, dt: np.ndarray):
    """The CTRA prediction of (n, 6) states over (n,) steps [s] and its Jacobian.

    Returns:
        (mean (n, 6), F (n, 6, 6)) with ``F = d mean / d state`` (the stop time taken as
        fixed), and the moving time (n,) [s].
    """
    x, y, th, v, om, a = state.T
    t = moving_time(v, a, dt)
    (s0, s1, s2), (c0, c1, c2) = _integrals(th, om, t, 2)
    dx = v * s0 + a * s1
    dy = v * c0 + a * c1
    mean = np.stack([x + dx, y + dy, th + om * t, v + a * t, om, a], axis=-1)
    n = state.shape[0]
    f = np.zeros((n, 6, 6))
    idx = np.arange(6)
    f[:, idx, idx] = 1.0
    f[:, 0, 2] = dy
    f[:, 0, 3] = s0
    f[:, 0, 4] = v * c1 + a * c2
    f[:, 0, 5] = s1
    f[:, 1, 2] = -dx
    f[:, 1, 3] = c0
    f[:, 1, 4] = -(v * s1 + a * s2)
    f[:, 1, 5] = c1
    f[:, 2, 4] = t
    f[:, 3, 5] = t
    return mean, f, t
