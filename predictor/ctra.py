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

__all__ = ["STATE", "JAC_COLS", "JAC_ROWS", "jacobian_matrix", "moving_time", "predict_mean",
           "predict_with_jacobian"]

STATE = ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "a_mps2")
"""Names of the state components, in order."""

_SMALL = 1e-2  # |omega T| below which the Taylor series is used
_DIAG = np.arange(6)
# Off-diagonal Jacobian entries (row, col): d x / d(theta, v, omega, a), the same for y,
# d theta / d omega, d v / d a.
JAC_ROWS = np.array([0, 0, 0, 0, 1, 1, 1, 1, 2, 3])
JAC_COLS = np.array([2, 3, 4, 5, 2, 3, 4, 5, 4, 5])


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
    tk = t
    for k in range(1, order + 1):
        big_s.append((k * big_c[k - 1] - tk * c1) / w)
        big_c.append((tk * s1 - k * big_s[k - 1]) / w)
        tk = tk * t
    if not small.any():
        return big_s, big_c
    # Taylor series in u: Sk = sum_n coef_n * t^(k+n+1) / (k+n+1), n = 0..3.
    powers = [t]
    for m in range(2, order + 5):
        powers.append(powers[-1] * t)
    p = [None] + [powers[m - 1] / m for m in range(1, order + 5)]   # p[m] = t^m / m
    w2 = omega * omega * 0.5
    w3 = w2 * omega * (1.0 / 3.0)
    sa, sb, sc, sd = s0, omega * c0, w2 * s0, w3 * c0
    ca, cb, cc, cd = c0, omega * s0, w2 * c0, w3 * s0
    out_s, out_c = [], []
    for k in range(order + 1):
        ts = sa * p[k + 1] + sb * p[k + 2] - sc * p[k + 3] - sd * p[k + 4]
        tc = ca * p[k + 1] - cb * p[k + 2] - cc * p[k + 3] + cd * p[k + 4]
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
    """The CTRA prediction of n states over (n,) steps [s] and its Jacobian, in
    components-first layout (what the batched filter uses: every operation then runs on
    contiguous (n,) rows).

    Args:
        state: (6, n) states (:data:`STATE` down the first axis).
        dt: (n,) non-negative steps [s].

    Returns:
        (mean (6, n), entries (10, n)): the Jacobian ``F = d mean / d state`` (the stop
        time taken as fixed) is the identity plus ``entries`` at (:data:`JAC_ROWS`,
        :data:`JAC_COLS`); :func:`jacobian_matrix` assembles it.
    """
    x, y, th, v, om, a = state
    t = moving_time(v, a, dt)
    (s0, s1, s2), (c0, c1, c2) = _integrals(th, om, t, 2)
    dx = v * s0 + a * s1
    dy = v * c0 + a * c1
    mean = np.stack([x + dx, y + dy, th + om * t, v + a * t, om, a])
    entries = np.stack([dy, s0, v * c1 + a * c2, s1, -dx, c0, -(v * s1 + a * s2), c1, t, t])
    return mean, entries


def jacobian_matrix(entries: np.ndarray) -> np.ndarray:
    """(n, 6, 6) Jacobians from the (10, n) entries of :func:`predict_with_jacobian`."""
    f = np.zeros((entries.shape[1], 6, 6))
    f[:, _DIAG, _DIAG] = 1.0
    f[:, JAC_ROWS, JAC_COLS] = entries.T
    return f
