"""The ``kalman`` estimator: a CTRA extended Kalman filter, batched over senders (issue 5).

Model. The core state is CTRA (:mod:`predictor.ctra`): position x, y [m], heading [rad],
speed [m/s], yaw rate [rad/s] and longitudinal acceleration [m/s^2], driven by white jerk
(density ``q_accel_mps3``) and white yaw acceleration (density ``q_yaw_dps2``). Its
process noise is the exact discrete noise of the two integrator chains (jerk -> a -> v ->
along-track position; yaw acceleration -> omega -> heading -> cross-track position, scaled
by speed), rotated into ENU by the heading. The steering wheel angle and the lateral
acceleration get their own random-walk filters (densities ``q_steer_dps`` and
``q_lat_mps3``): a constant turn rate at a steady speed means a constant steering angle
and lateral acceleration, so holding their filtered values is the CTRA-consistent
prediction. Every BSM field measures a state directly, so the update is sequential and
scalar (no matrix inverse), per component, skipping components a frame lacks (NaN);
heading innovations are wrapped to [-pi, pi).

Noise. Measurement variances are the J2735 quantisation, LSB^2 / 12 (position 1e-7 deg
~ 1.1 cm, speed 0.02 m/s, heading 0.0125 deg, yaw rate 0.01 deg/s, steering 1.5 deg,
acceleration 0.01 m/s^2), plus, for position, the square of the BSM's own 1-sigma
accuracy (``Received.pos_sigma_m``, its semi-major axis), or of ``pos_sigma_m`` where a
frame does not give it. The default 1.5 m is the open-sky 1-sigma horizontal error of the
single-frequency, non-RTK automotive GNSS receivers typical of DSRC on-board units (their
data sheets quote 1.5 to 2.5 m CEP); a smaller value trusts raw positions more.

Initialisation and outputs. A sender's filter starts at its first used frame with a
position (measured components taken as they are, the others from wide priors), so the
CTRA signals are NaN before that. A grid value is the filter's state at the newest used
frame predicted to the grid time (online), or the smoothed state (offline, a
Rauch-Tung-Striebel pass over the frames; aux signals smoothed likewise) predicted the same
way. A signal is NaN until first heard; at age 0 (a frame's gen time on the grid point)
the frame's own values are returned as received, so the estimator only fills gaps.

Implementation. Own vectorized numpy rather than filterpy: filterpy (unmaintained) keeps
one filter object per sender and steps them in Python, about a thousand times slower than
the target of 1e6 grid samples per second. Here the loop runs over frame *ranks* (the k-th
used frame of every sender at once), each step a handful of array operations on (n_senders,
6, 6) stacks, and the grid values come from one vectorized CTRA prediction of all
(n_senders, n_steps) points.
"""

from __future__ import annotations

import math

import numpy as np

from .ctra import predict_mean, predict_with_jacobian
from .estimator import Estimator
from .reception import Frames, TIME_EPS_S
from .signals import INDEX, SIGNALS

__all__ = ["Kalman", "LSB"]

_INF = math.inf

#: J2735 resolution (one LSB) of each signal, in the signal's unit ([m], [m/s], [deg],
#: [deg/s], [m/s^2]). Position: 1e-7 deg of latitude ~ 1.11 cm.
LSB = {"x_m": 0.0111, "y_m": 0.0111, "speed_mps": 0.02, "heading_deg": 0.0125,
       "steering_wheel_deg": 1.5, "yaw_rate_dps": 0.01, "accel_lon_mps2": 0.01,
       "accel_lat_mps2": 0.01}

#: Signals of the CTRA state, in state order, and their scale from signal to state units.
_CORE = ("x_m", "y_m", "heading_deg", "speed_mps", "yaw_rate_dps", "accel_lon_mps2")
_CORE_IDX = [INDEX[n] for n in _CORE]
_CORE_SCALE = np.array([1.0, 1.0, math.pi / 180, 1.0, math.pi / 180, 1.0])
#: Prior standard deviations of unmeasured state components at initialisation.
_PRIOR_SD = np.array([10.0, 10.0, math.pi, 15.0, math.radians(20.0), 3.0])
_AUX = ("steering_wheel_deg", "accel_lat_mps2")
_AUX_IDX = [INDEX[n] for n in _AUX]

# Entries of the process-noise matrix, state order (x, y, theta, v, omega, a).
_Q_ROWS = np.array([0, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 3, 3, 5, 2, 2, 4])
_Q_COLS = np.array([0, 1, 1, 3, 3, 5, 5, 2, 2, 4, 4, 3, 5, 5, 2, 4, 4])


class Kalman(Estimator):
    """CTRA extended Kalman filter (see the module docstring).

    Parameters
    ----------
    q_accel_mps3 : float, default 1.0
        Density of the white jerk [m/s^3/sqrt(Hz)] (its PSD is the square).
    q_yaw_dps2 : float, default 5.0
        Density of the white yaw acceleration [deg/s^2/sqrt(Hz)].
    q_steer_dps : float, default 10.0
        Density of the steering wheel angle's random walk [deg/s/sqrt(Hz)].
    q_lat_mps3 : float, default 1.0
        Density of the lateral acceleration's random walk [m/s^3/sqrt(Hz)].
    pos_sigma_m : float, default 1.5
        1-sigma horizontal position error [m] of frames without their own accuracy.
    """

    name = "kalman"
    ranges = {name: (0.0, _INF, False) for name in
              ("q_accel_mps3", "q_yaw_dps2", "q_steer_dps", "q_lat_mps3", "pos_sigma_m")}

    def __init__(self, q_accel_mps3=1.0, q_yaw_dps2=5.0, q_steer_dps=10.0, q_lat_mps3=1.0,
                 pos_sigma_m=1.5):
        self.q_accel_mps3 = q_accel_mps3
        self.q_yaw_dps2 = q_yaw_dps2
        self.q_steer_dps = q_steer_dps
        self.q_lat_mps3 = q_lat_mps3
        self.pos_sigma_m = pos_sigma_m

    def estimate(self, frames: Frames) -> np.ndarray:
        n_senders, n_steps = frames.shape
        if frames.gen_s.shape[1] == 0:
            return np.full((n_senders, n_steps, len(SIGNALS)), np.nan)
        core, aux = self._filter(frames, smooth=frames.mode == "offline")
        age = frames.grid_s - frames.at_steps(frames.gen_s)
        with np.errstate(invalid="ignore"):
            state = predict_mean(frames.at_steps(core), np.where(frames.last >= 0, age, 0.0))
        out = np.empty((n_senders, n_steps, len(SIGNALS)))
        out[:, :, _CORE_IDX] = state / _CORE_SCALE
        out[:, :, INDEX["heading_deg"]] = np.mod(out[:, :, INDEX["heading_deg"]], 360.0)
        out[:, :, _AUX_IDX] = frames.at_steps(aux)
        heard = frames.newest_available() >= 0
        measured = frames.at_steps(frames.values)
        fresh = (frames.last >= 0) & (np.abs(age) <= TIME_EPS_S)
        out = np.where(fresh[:, :, None] & np.isfinite(measured), measured, out)
        return np.where(heard, out, np.nan)

    def _filter(self, frames: Frames, smooth: bool):
        """Posterior (or smoothed) states at every used frame: core (n_senders, n_used, 6)
        in state units and aux (n_senders, n_used, 2) in signal units; NaN before the
        filter (or the aux signal) starts."""
        n_senders, n_used = frames.gen_s.shape
        gen = np.ascontiguousarray(frames.gen_s.T)                        # (K, S)
        z_all = np.ascontiguousarray(
            (frames.values[:, :, _CORE_IDX] * _CORE_SCALE).transpose(1, 0, 2))  # (K, S, 6)
        za_all = np.ascontiguousarray(frames.values[:, :, _AUX_IDX].transpose(1, 0, 2))
        sigma = frames.pos_sigma_m.T
        sigma = np.where(np.isfinite(sigma), sigma, self.pos_sigma_m)
        lsb_var = np.array([LSB[n] ** 2 / 12.0 for n in _CORE]) * _CORE_SCALE ** 2
        pos_var = sigma ** 2 + lsb_var[0]                                  # (K, S)
        aux_var = np.array([LSB[n] ** 2 / 12.0 for n in _AUX])
        qa = self.q_accel_mps3 ** 2
        qw = math.radians(self.q_yaw_dps2) ** 2
        q_aux = np.array([self.q_steer_dps, self.q_lat_mps3]) ** 2
        prior_var = _PRIOR_SD ** 2

        x = np.zeros((n_senders, 6))
        p = np.zeros((n_senders, 6, 6))
        started = np.zeros(n_senders, bool)
        g_last = np.zeros(n_senders)
        xa = np.zeros((n_senders, 2))
        pa = np.zeros((n_senders, 2))
        started_a = np.zeros((n_senders, 2), bool)
        post = np.full((n_used, n_senders, 6), np.nan)
        post_a = np.full((n_used, n_senders, 2), np.nan)
        if smooth:
            keep_p = np.zeros((n_used, n_senders, 6, 6))
            keep_prior = np.zeros((n_used, n_senders, 6))
            keep_pp = np.zeros((n_used, n_senders, 6, 6))
            keep_f = np.zeros((n_used, n_senders, 6, 6))
            keep_pa = np.zeros((n_used, n_senders, 2))
            keep_ppa = np.ones((n_used, n_senders, 2))
            stepped = np.zeros((n_used, n_senders), bool)
            stepped_a = np.zeros((n_used, n_senders, 2), bool)
        r = np.empty((n_senders, 6))
        r[:] = lsb_var
        for k in range(n_used):
            g = gen[k]
            z = z_all[k]
            have = np.isfinite(z)
            present = np.isfinite(g)
            step = started & present
            dt = np.where(step, g - g_last, 0.0)
            # Predict (rows not stepping have dt = 0: F = I, Q = 0).
            x, f, _ = predict_with_jacobian(x, dt)
            p = f @ p @ f.transpose(0, 2, 1)
            p[:, _Q_ROWS, _Q_COLS] += _process_noise(x, dt, qa, qw)
            p[:, _Q_COLS, _Q_ROWS] = p[:, _Q_ROWS, _Q_COLS]
            if smooth:
                keep_prior[k] = x
                keep_pp[k] = p
                keep_f[k] = f
                stepped[k] = step
            # Update, one measured component at a time.
            r[:, 0] = r[:, 1] = pos_var[k]
            use = have & step[:, None]
            for i in range(6):
                mi = use[:, i]
                if not mi.any():
                    continue
                col = p[:, :, i]
                innov = z[:, i] - x[:, i]
                if i == 2:
                    innov = np.mod(innov + math.pi, 2 * math.pi) - math.pi
                inv = np.where(mi, 1.0 / (col[:, i] + r[:, i]), 0.0)
                gain = col * inv[:, None]
                x = x + gain * np.where(mi, innov, 0.0)[:, None]
                p = p - gain[:, :, None] * p[:, i, None, :]
            x[:, 2] = np.mod(x[:, 2] + math.pi, 2 * math.pi) - math.pi
            # Start the filters that get their first position.
            start = ~started & have[:, 0] & have[:, 1]
            if start.any():
                r0 = r[start]
                hv = have[start]
                x[start] = np.where(hv, z[start], 0.0)
                p[start] = 0.0
                p[start] = np.where(hv, r0, prior_var)[:, :, None] * np.eye(6)
                started |= start
            g_last = np.where(step | start, g, g_last)
            post[k] = np.where(started[:, None], x, np.nan)
            # Aux random walks: predict from the previous used frame, update if measured.
            za = za_all[k]
            have_a = np.isfinite(za)
            step_a = started_a & present[:, None]
            pa = pa + q_aux * np.where(step_a, _aux_dt(gen, k), 0.0)
            if smooth:
                keep_ppa[k] = np.where(step_a, pa, 1.0)
                stepped_a[k] = step_a
            upd_a = have_a & step_a
            gain_a = np.where(upd_a, pa / (pa + aux_var), 0.0)
            xa = xa + gain_a * np.where(upd_a, za - xa, 0.0)
            pa = pa * (1.0 - gain_a)
            new_a = have_a & ~started_a
            xa = np.where(new_a, za, xa)
            pa = np.where(new_a, aux_var, pa)
            started_a |= new_a
            post_a[k] = np.where(started_a, xa, np.nan)
            if smooth:
                keep_p[k] = p
                keep_pa[k] = pa
        if smooth:
            post, post_a = _rts(post, keep_p, keep_prior, keep_pp, keep_f, stepped,
                                post_a, keep_pa, keep_ppa, stepped_a)
        return post.transpose(1, 0, 2), post_a.transpose(1, 0, 2)


def _aux_dt(gen: np.ndarray, k: int) -> np.ndarray:
    """(S, 1) time [s] from each sender's previous used frame to frame k (0 at k = 0)."""
    if k == 0:
        return np.zeros((gen.shape[1], 1))
    return np.nan_to_num(gen[k] - gen[k - 1])[:, None]


def _process_noise(x: np.ndarray, dt: np.ndarray, qa: float, qw: float) -> np.ndarray:
    """(S, 17) process-noise entries (rows :data:`_Q_ROWS`, cols :data:`_Q_COLS`) over (S,)
    steps [s] for states (S, 6): the jerk chain along the heading and the yaw-acceleration
    chain across it (scaled by speed)."""
    th, v = x[:, 2], np.abs(x[:, 3])
    ue, un = np.sin(th), np.cos(th)     # along-track unit vector (east, north)
    ne, nn = un, -ue                     # d(velocity direction) / d(theta)
    t1 = dt
    t2 = t1 * t1
    t3 = t2 * t1
    t4 = t3 * t1
    t5 = t4 * t1
    app, apv, apa = qa * t5 / 20, qa * t4 / 8, qa * t3 / 6
    cll, clt, clw = qw * v * v * t5 / 20, qw * v * t4 / 8, qw * v * t3 / 6
    return np.stack([
        app * ue * ue + cll * ne * ne, app * ue * un + cll * ne * nn,
        app * un * un + cll * nn * nn,
        ue * apv, un * apv, ue * apa, un * apa,
        ne * clt, nn * clt, ne * clw, nn * clw,
        qa * t3 / 3, qa * t2 / 2, qa * t1,
        qw * t3 / 3, qw * t2 / 2, qw * t1], axis=1)


def _rts(post, keep_p, keep_prior, keep_pp, keep_f, stepped, post_a, keep_pa, keep_ppa,
         stepped_a):
    """Rauch-Tung-Striebel means (the covariances are not needed for them), (K, S, ...)."""
    smooth = post.copy()
    smooth_a = post_a.copy()
    eye = np.eye(6)
    for k in range(post.shape[0] - 2, -1, -1):
        nxt = stepped[k + 1]
        if nxt.any():
            pp = np.where(nxt[:, None, None], keep_pp[k + 1], eye)
            # C = P_k F^T Pp^-1  <=>  C^T = Pp^-1 F P_k (Pp, P_k symmetric).
            ct = np.linalg.solve(pp, keep_f[k + 1] @ keep_p[k])
            d = smooth[k + 1] - keep_prior[k + 1]
            d[:, 2] = np.mod(d[:, 2] + math.pi, 2 * math.pi) - math.pi
            d = np.where(nxt[:, None], d, 0.0)
            gain = np.einsum("sji,sj->si", ct, d)
            smooth[k] = np.where(nxt[:, None], post[k] + gain, post[k])
        nxt_a = stepped_a[k + 1]
        c_a = np.where(nxt_a, keep_pa[k] / keep_ppa[k + 1], 0.0)
        smooth_a[k] = np.where(nxt_a, post_a[k] + c_a * (smooth_a[k + 1] - post_a[k]),
                               post_a[k])
    smooth[:, :, 2] = np.mod(smooth[:, :, 2] + math.pi, 2 * math.pi) - math.pi
    return smooth, smooth_a
