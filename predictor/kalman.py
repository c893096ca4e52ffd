"""The ``kalman`` estimator: a CTRA extended Kalman filter, batched over senders (issue 5).

Model. The core state is CTRA (:mod:`predictor.ctra`): position x, y [m], heading [rad],
speed [m/s], yaw rate [rad/s] and longitudinal acceleration [m/s^2], driven by white jerk
(density ``q_accel_mps3``) and white yaw acceleration (density ``q_yaw_dps2``). Its
process noise is the exact discrete noise of the two integrator chains (jerk -> a -> v ->
along-track position; yaw acceleration -> omega -> heading -> cross-track position, scaled
by speed), rotated into ENU by the heading, plus a small position random walk
(``q_pos_mps``) for what the chains leave out. The steering wheel angle and the lateral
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
frame does not give it. The default 1.5 m is a judgement, not a measurement: a typical
open-sky 1-sigma horizontal error of a single-frequency, non-RTK GNSS receiver such as
DSRC on-board units carry (J2735's semi-major axis is a 1-sigma figure). Use a smaller
value for RTK-grade or smoothed positions (NGSIM's are smoothed video tracks).

Faulty speed sensors. Real BSMs can carry a speed that contradicts their own fixes (an
NYC pilot sender reports 5.68 m/s throughout while its fixes move at 22 m/s): trusted at
its quantisation variance, such a speed drags the filter's positions metres behind the
fixes. :func:`speed_faults` checks each frame's reported speeds over the last 2 s against
the distance between the fixes (causal); where they disagree beyond the fixes' noise the
speed is not used as a measurement, the filter restarts once from that frame with the
speed along the fixes, and positions move by the filter's speed while the speed signal
reported between frames is the sender's own, held (what its next BSM would say). Limit:
a fix that jumps by more than the gate (~11 m at 1.5 m sigma) with a right speed is
taken for a speed fault too (for up to 2 s, until the jump leaves the window).

Initialisation and outputs. A sender's filter starts at its first used frame with a
position (measured components taken as they are, the others from wide priors), so the
CTRA signals are NaN before that. A grid value is the filter's state at the newest used
frame predicted to the grid time (online), or the smoothed state (offline, a
Rauch-Tung-Striebel pass over the frames; aux signals smoothed likewise) predicted the same
way (offline keeps every frame's covariance: about 3 x 36 floats per sender and frame).
A signal is NaN until first heard; at age 0 (a frame's gen time on the grid point) the
frame's own values are returned as received, so the estimator only fills gaps (a signal
the frame lacks comes from the filter).

Implementation. Own vectorized numpy rather than filterpy: filterpy (unmaintained) keeps
one filter object per sender and steps it from Python, so the benchmark's 4.4 million
frames would each cost a Python-level predict and update with small-matrix calls (an
estimate of minutes, against the target of seconds). Here the loop runs over frame
*ranks* (the k-th used frame of every sender at once) in a components-first layout
(state (6, n_senders), covariance (6, 6, n_senders)), so each of its ~150 array operations
per rank runs on contiguous rows of n_senders values, and F P F^T uses the Jacobian's
sparsity; the grid values come from one vectorized CTRA prediction of every grid point
that falls between frames.
"""

from __future__ import annotations

import math

import numpy as np

from .ctra import jacobian_matrix, predict_mean, predict_terms
from .estimator import Estimator
from .reception import Frames, TIME_EPS_S
from .signals import INDEX, SIGNALS

__all__ = ["Kalman", "LSB", "speed_faults", "SPEED_CHECK_WINDOW_S"]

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
_INV_SCALE = 1.0 / _CORE_SCALE
#: Prior standard deviations of unmeasured state components at initialisation.
_PRIOR_SD = np.array([10.0, 10.0, math.pi, 15.0, math.radians(20.0), 3.0])
_AUX = ("steering_wheel_deg", "accel_lat_mps2")
_AUX_IDX = [INDEX[n] for n in _AUX]
_HEADING = INDEX["heading_deg"]
_SPEED = INDEX["speed_mps"]
_SPEED_CORE = _CORE.index("speed_mps")
#: Column of the filter's tables holding the filter's own speed where the sender's speed
#: sensor is faulty (:func:`speed_faults`); NaN elsewhere.
_KIN = len(SIGNALS)

#: Window [s] over which :func:`speed_faults` checks reported speeds against the fixes.
SPEED_CHECK_WINDOW_S = 2.0
#: Allowed disagreement of that check, in standard deviations of the two fixes' errors.
SPEED_CHECK_SIGMAS = 5.0
#: Allowed disagreement relative to the distance (chord against arc in a turn, the
#: trapezoid rule against a changing speed).
SPEED_CHECK_REL = 0.1

class Kalman(Estimator):
    """CTRA extended Kalman filter (see the module docstring).

    Parameters
    ----------
    q_accel_mps3 : float, default 1.0
        Density of the white jerk [m/s^3/sqrt(Hz)] (its PSD is the square).
    q_yaw_dps2 : float, default 5.0
        Density of the white yaw acceleration [deg/s^2/sqrt(Hz)].
    q_pos_mps : float, default 0.5
        Density of a white velocity error on the position [m/s/sqrt(Hz)]: what the CTRA
        chains do not model (GNSS drift against the speed and heading sensors, whose
        quantisation-only noise would otherwise pin the position to dead reckoning).
    q_steer_dps : float, default 10.0
        Density of the steering wheel angle's random walk [deg/s/sqrt(Hz)].
    q_lat_mps3 : float, default 1.0
        Density of the lateral acceleration's random walk [m/s^3/sqrt(Hz)].
    pos_sigma_m : float, default 1.5
        1-sigma horizontal position error [m] of frames without their own accuracy.
    """

    name = "kalman"
    ranges = {name: (0.0, _INF, False) for name in
              ("q_accel_mps3", "q_yaw_dps2", "q_pos_mps", "q_steer_dps", "q_lat_mps3",
               "pos_sigma_m")}

    def __init__(self, q_accel_mps3=1.0, q_yaw_dps2=5.0, q_pos_mps=0.5, q_steer_dps=10.0,
                 q_lat_mps3=1.0, pos_sigma_m=1.5):
        self.q_accel_mps3 = q_accel_mps3
        self.q_yaw_dps2 = q_yaw_dps2
        self.q_pos_mps = q_pos_mps
        self.q_steer_dps = q_steer_dps
        self.q_lat_mps3 = q_lat_mps3
        self.pos_sigma_m = pos_sigma_m

    def estimate(self, frames: Frames) -> np.ndarray:
        n_senders, n_steps = frames.shape
        n_used = frames.gen_s.shape[1]
        if n_used == 0:
            return np.full((n_senders, n_steps, len(SIGNALS)), np.nan)
        out = np.empty((n_senders, n_steps, len(SIGNALS)))     # every row written below
        values = frames.values
        table = values.reshape(-1, len(SIGNALS)) if values.flags.c_contiguous else None
        age_all = frames.age_s()
        need = np.zeros(n_used * n_senders, bool)
        # Pass 1, in blocks of senders (temporaries in cache). At a frame's own time: its
        # values as received; every step first gets its newest frame's row (one gather,
        # in sender order); steps between frames are overwritten in pass 2, steps before
        # any frame reset. Marks the frames some step needs from the filter: those a gap
        # follows and those lacking a signal at their own step.
        width = max(1, _STEP_CHUNK // max(n_steps, 1))
        blocks = []
        for lo in range(0, n_senders, width):
            hi = min(lo + width, n_senders)
            senders = np.arange(lo, hi)[:, None]
            last = frames.last[lo:hi]
            known = (last >= 0).ravel()
            last = np.maximum(last, 0)
            age = age_all[lo:hi].ravel()
            at_frame = known & (np.abs(age) <= TIME_EPS_S)
            flat = out[lo:hi].reshape(-1, len(SIGNALS))
            if table is not None:
                np.take(table, (senders * n_used + last).ravel(), axis=0, out=flat)
            else:
                flat[:] = values[np.repeat(senders.ravel(), n_steps), last.ravel()]
            if not known.all():
                flat[~known] = np.nan
            rows = (last * n_senders + senders).ravel()          # frame-major (k, s)
            lacks = np.isnan(flat) & at_frame[:, None]
            which = np.nonzero(lacks) if lacks.any() else None
            if which is not None:
                need[rows[which[0]]] = True
            between = np.flatnonzero(known & ~at_frame)
            need[rows[between]] = True
            blocks.append((flat, which, rows, between, age))
        post, heard = self._filter(frames, frames.mode == "offline", need)
        slot = np.cumsum(need) - 1                            # frame-major row -> table row
        # Pass 2: what a frame lacks from the filter; between frames, the filter's state
        # predicted to the grid time.
        for flat, which, rows, between, age in blocks:
            if which is not None:
                picked = slot[rows[which[0]]]
                flat[which] = np.where(heard[picked, which[1]], post[picked, which[1]],
                                       np.nan)
            if not between.size:
                continue
            picked = slot[rows[between]]
            block = np.take(post, picked, axis=0)
            core = block[:, _CORE_IDX]
            kinematic = block[:, _KIN]
            faulty = np.isfinite(kinematic)
            any_faulty = faulty.any()
            if any_faulty:   # a faulty speed sensor: move by the filter's, report the held
                reported = core[:, _SPEED_CORE].copy()
                core[faulty, _SPEED_CORE] = kinematic[faulty]
            with np.errstate(invalid="ignore"):
                core = predict_mean(core * _CORE_SCALE, age[between]) * _INV_SCALE
            if any_faulty:
                core[faulty, _SPEED_CORE] = reported[faulty]
            block[:, _CORE_IDX] = core
            block = block[:, :len(SIGNALS)]
            block[~np.take(heard, picked, axis=0)] = np.nan
            flat[between] = block
        return out

    def _filter(self, frames: Frames, smooth: bool, need: np.ndarray):
        """Run the filters over every sender's used frames, frame rank by frame rank.

        ``need`` (n_used * n_senders,) bool marks the frames wanted, frame-major (entry
        k * n_senders + s is sender s's k-th used frame). Returns two tables with a row
        per wanted frame, in that order: ``post`` (len(SIGNALS) + 1 columns) the posterior
        (or, with ``smooth``, smoothed) state in signal units, NaN before the filter
        starts, where a frame's reported speed failed :func:`speed_faults` the held
        reported speed in the speed column and the filter's speed [m/s] in the last
        column (NaN elsewhere), and ``heard`` (bool, len(SIGNALS) columns) whether each
        signal has been heard by then.

        Components-first layout inside: state (6, S), covariance (6, 6, S), so each
        operation runs on contiguous rows of n_senders values.
        """
        n_senders, n_used = frames.gen_s.shape
        n_sig = len(SIGNALS)
        gen = np.ascontiguousarray(frames.gen_s.T)                           # (K, S)
        vals = frames.values                                                 # (S, K, 8)
        sigma = frames.pos_sigma_m.T
        sigma = np.where(np.isfinite(sigma), sigma, self.pos_sigma_m)
        lsb_var = np.array([LSB[n] ** 2 / 12.0 for n in _CORE]) * _CORE_SCALE ** 2
        pos_var = sigma ** 2 + lsb_var[0]                                     # (K, S)
        aux_var = np.array([LSB[n] ** 2 / 12.0 for n in _AUX])[:, None]
        qa = self.q_accel_mps3 ** 2
        qw = math.radians(self.q_yaw_dps2) ** 2
        qp = self.q_pos_mps ** 2
        q_aux = (np.array([self.q_steer_dps, self.q_lat_mps3]) ** 2)[:, None]
        prior_var = (_PRIOR_SD ** 2)[:, None]
        scale = _CORE_SCALE[:, None]
        inv_scale = _INV_SCALE[:, None]

        faults, chord_v, chord_var, held_v = speed_faults(frames.gen_s, vals, sigma.T ** 2)
        faults_t = np.ascontiguousarray(faults.T)                             # (K, S)
        any_faults = bool(faults.any())
        was_faulty = np.zeros(n_senders, bool)
        x = np.zeros((6, n_senders))
        p = np.zeros((6, 6, n_senders))
        started = np.zeros(n_senders, bool)
        g_last = np.zeros(n_senders)
        xa = np.zeros((2, n_senders))
        pa = np.zeros((2, n_senders))
        started_a = np.zeros((2, n_senders), bool)
        heard = np.zeros((n_sig, n_senders), bool)
        order = np.flatnonzero(need)
        bounds = np.searchsorted(order, np.arange(n_used + 1) * n_senders)
        n_need = order.size
        post_t = np.empty((n_need, n_sig + 1))
        post_t[:, _KIN] = np.nan
        heard_t = np.empty((n_need, n_sig), bool)
        row = np.empty((n_sig, n_senders))
        if smooth:
            post = np.full((n_used, 6, n_senders), np.nan)
            post_a = np.full((n_used, 2, n_senders), np.nan)
            keep_p = np.zeros((n_used, 6, 6, n_senders))
            keep_prior = np.zeros((n_used, 6, n_senders))
            keep_pp = np.zeros((n_used, 6, 6, n_senders))
            keep_j = np.zeros((n_used, 10, n_senders))
            keep_pa = np.zeros((n_used, 2, n_senders))
            keep_ppa = np.ones((n_used, 2, n_senders))
            stepped = np.zeros((n_used, n_senders), bool)
            stepped_a = np.zeros((n_used, 2, n_senders), bool)
        r = np.empty((6, n_senders))
        r[:] = lsb_var[:, None]
        eye = np.eye(6)[:, :, None]
        # Work buffers, reused at every rank (out= everywhere: no allocation per rank).
        tmp = np.empty((6, 6, n_senders))
        rows01 = np.empty((2, 6, n_senders))         # rows 0, 1 of F P - P
        rows_t = np.empty((2, 6, n_senders))
        cols01 = np.empty((6, 2, n_senders))         # columns 0, 1 of (F P) F^T - F P
        cols_t = np.empty((6, 2, n_senders))
        pos_jac = np.empty((4, 2, n_senders))        # Jacobian's position rows
        rows23 = np.empty((2, 6, n_senders))
        cols23 = np.empty((6, 2, n_senders))
        innov = np.empty(n_senders)
        inv = np.empty(n_senders)
        gain = np.empty((6, n_senders))
        dx_gain = np.empty((6, n_senders))
        present_all = np.isfinite(gen)                                       # (K, S)
        aux_dt = np.empty(n_senders)
        for k in range(n_used):
            j = k % _RANK_BLOCK
            if j == 0:
                # A block of ranks components-first at once (one strided gather per
                # block rather than per rank).
                v_b = np.ascontiguousarray(vals[:, k:k + _RANK_BLOCK].transpose(1, 2, 0))
                have8_b = np.isfinite(v_b) & present_all[k:k + _RANK_BLOCK, None, :]
                z_b = v_b[:, _CORE_IDX] * scale                              # (b, 6, S)
                have_b = have8_b[:, _CORE_IDX]
                za_b = v_b[:, _AUX_IDX]
                have_a_b = have8_b[:, _AUX_IDX]
            g = gen[k]
            z = z_b[j]
            present = present_all[k]
            have8 = have8_b[j]
            have = have_b[j]
            if any_faults:
                faulty = faults_t[k]
                have[3] &= ~faulty
                restart = faulty & ~was_faulty & started & present
                was_faulty = np.where(present, faulty, was_faulty)
            step = started & present
            dt = np.where(step, g - g_last, 0.0)
            # Predict (rows not stepping have dt = 0: F = I, Q = 0). F = I + sparse entries.
            dx, dy, t = predict_terms(x, dt, pos_jac)
            # In place, rows then columns: rows / columns 0 and 1 read 2..5 before those
            # change, 2 and 3 read only 4 and 5, which never change. Rows 0 and 1 (and
            # columns 0 and 1) in one pass: p[r] += sum_c F[r, 2 + c] p[2 + c].
            np.multiply(pos_jac[0][:, None], p[2], out=rows01)
            for c in (1, 2, 3):
                np.multiply(pos_jac[c][:, None], p[2 + c], out=rows_t)
                rows01 += rows_t
            p[0:2] += rows01
            np.multiply(t, p[4:6], out=rows23)
            p[2:4] += rows23
            np.multiply(pos_jac[0][None], p[:, 2, None], out=cols01)
            for c in (1, 2, 3):
                np.multiply(pos_jac[c][None], p[:, 2 + c, None], out=cols_t)
                cols01 += cols_t
            p[:, 0:2] += cols01
            np.multiply(t, p[:, 4:6], out=cols23)
            p[:, 2:4] += cols23
            _add_process_noise(p, x, dt, qa, qw, qp)
            x[0] += dx
            x[1] += dy
            x[2] += x[4] * t
            x[3] += x[5] * t
            if smooth:
                keep_prior[k] = x
                keep_pp[k] = p
                keep_j[k, 0:4] = pos_jac[:, 0]
                keep_j[k, 4:8] = pos_jac[:, 1]
                keep_j[k, 8] = t
                keep_j[k, 9] = t
                stepped[k] = step
            # Update, one measured component at a time.
            r[0] = r[1] = pos_var[k]
            use = have & step
            every = use.all()
            for i in range(6):
                mi = use[i]
                if not every and not mi.any():
                    continue
                col = p[:, i]
                np.subtract(z[i], x[i], out=innov)
                if i == 2:
                    innov += math.pi
                    np.mod(innov, 2 * math.pi, out=innov)
                    innov -= math.pi
                np.add(col[i], r[i], out=inv)
                np.divide(1.0, inv, out=inv)
                if not every and not mi.all():
                    inv[~mi] = 0.0
                    innov[~mi] = 0.0
                np.multiply(col, inv, out=gain)
                np.multiply(gain, innov, out=dx_gain)
                x += dx_gain
                np.multiply(gain[:, None, :], p[i][None, :, :], out=tmp)
                p -= tmp
            x[2] = np.mod(x[2] + math.pi, 2 * math.pi) - math.pi
            # Start the filters that get their first position.
            start = ~started & have[0] & have[1]
            if start.any():
                hv = have[:, start]
                x[:, start] = np.where(hv, z[:, start], 0.0)
                p[:, :, start] = eye * np.where(hv, r[:, start], prior_var)[None, :, :]
                started |= start
            if any_faults and restart.any():
                # The speed sensor was just found faulty: what the filter built on it is
                # wrong, so restart from this frame with the speed along the fixes.
                restart &= have[0] & have[1]
                hv = have[:, restart]
                zr = np.where(hv, z[:, restart], x[:, restart])
                zr[3] = chord_v[restart, k]
                var = np.where(hv, r[:, restart], prior_var)
                var[3] = chord_var[restart, k]
                x[:, restart] = zr
                p[:, :, restart] = eye * var[None, :, :]
                if smooth:
                    stepped[k] &= ~restart
            g_last = np.where(step | start, g, g_last)
            # Aux random walks: predict from the previous used frame, update if measured.
            have_a = have_a_b[j]
            za = za_b[j]
            step_a = started_a & present
            if k:        # step_a implies frames k - 1 and k exist (dt finite)
                np.subtract(g, gen[k - 1], out=aux_dt)
                pa += q_aux * np.where(step_a, aux_dt, 0.0)
            if smooth:
                keep_ppa[k] = np.where(step_a, pa, 1.0)
                stepped_a[k] = step_a
            upd_a = have_a & step_a
            gain_a = np.where(upd_a, pa / (pa + aux_var), 0.0)
            xa += gain_a * np.where(upd_a, za - xa, 0.0)
            pa *= 1.0 - gain_a
            new_a = have_a & ~started_a
            np.copyto(xa, za, where=new_a)
            np.copyto(pa, aux_var, where=new_a)
            started_a |= new_a
            # The tables.
            heard |= have8
            row[_CORE_IDX] = np.where(started, x * inv_scale, np.nan)
            row[_AUX_IDX] = np.where(started_a, xa, np.nan)
            b0, b1 = bounds[k], bounds[k + 1]
            if b1 > b0:
                sel = order[b0:b1] - k * n_senders
                post_t[b0:b1, :n_sig] = row[:, sel].T
                heard_t[b0:b1] = heard[:, sel].T
                if any_faults:
                    fs = faulty[sel]
                    if fs.any():
                        block = post_t[b0:b1]
                        block[fs, _KIN] = row[_SPEED, sel[fs]]
                        block[fs, _SPEED] = held_v[sel[fs], k]
            if smooth:
                post[k] = np.where(started, x, np.nan)
                post_a[k] = row[_AUX_IDX]
                keep_p[k] = p
                keep_pa[k] = pa
        if smooth:
            post, post_a = _rts(post, keep_p, keep_prior, keep_pp, keep_j, stepped,
                                post_a, keep_pa, keep_ppa, stepped_a)
            kk, ss = np.divmod(order, n_senders)
            post_t[:, _CORE_IDX] = post[kk, :, ss] * _INV_SCALE
            post_t[:, _AUX_IDX] = post_a[kk, :, ss]
            if any_faults:
                fs = faults_t[kk, ss]
                post_t[:, _KIN] = np.where(fs, post_t[:, _SPEED], np.nan)
                post_t[:, _SPEED] = np.where(fs, held_v[ss, kk], post_t[:, _SPEED])
        return post_t, heard_t


def speed_faults(gen_s: np.ndarray, values: np.ndarray, pos_var_m2: np.ndarray,
                 window_s: float = SPEED_CHECK_WINDOW_S):
    """Frames whose reported speed disagrees with the sender's own position fixes.

    A real speed field can be wrong while the fixes are right (one NYC pilot sender
    reports a constant 5.68 m/s at 22 m/s; another 0 m/s while it moves): a filter that
    trusts such a speed (its variance is the quantisation's) lets the positions lag the
    fixes by metres. For each frame k the check takes j, the sender's earliest used frame
    at most ``window_s`` older, and compares the distance between the two fixes, D, with
    the distance the reported speeds cover from j to k (trapezoid rule), I: frame k is
    faulty iff ``|D - I| > 5 sqrt(var_j + var_k) + 0.1 max(D, I)``
    (:data:`SPEED_CHECK_SIGMAS`, :data:`SPEED_CHECK_REL`). Causal (frames up to k only);
    a missing position or speed is held from the sender's previous frame that has one.

    Args:
        gen_s: (n_senders, n_used) gen times [s], increasing per sender, NaN padding.
        values: (n_senders, n_used, len(SIGNALS)) the frames' values (NaN unavailable).
        pos_var_m2: (n_senders, n_used) variance [m^2] of each fix's position error.
        window_s: the check's window [s].

    Returns:
        (faulty (n_senders, n_used) bool, the chord speed D / (t_k - t_j) [m/s], its
        variance (var_j + var_k) / (t_k - t_j)^2 [m^2/s^2], the reported speed held
        [m/s]), the last three (n_senders, n_used) float64 valid where ``faulty`` (NaN
        elsewhere), or all three None when no frame is faulty.

    Senders are checked in blocks of :data:`_FAULT_BLOCK` (independent of each other),
    so the temporaries stay in cache.
    """
    n_senders, n_used = gen_s.shape
    faulty = np.zeros((n_senders, n_used), bool)
    found = []
    for lo in range(0, n_senders, _FAULT_BLOCK):
        hi = min(lo + _FAULT_BLOCK, n_senders)
        part = _speed_faults_block(gen_s[lo:hi], values[lo:hi], pos_var_m2[lo:hi], window_s)
        if part is not None:
            faulty[lo:hi] = part[0]
            found.append((lo, hi, part))
    if not found:
        return faulty, None, None, None
    chord, chord_var, held = (np.full((n_senders, n_used), np.nan) for _ in range(3))
    for lo, hi, (_, c, cv, h) in found:
        chord[lo:hi], chord_var[lo:hi], held[lo:hi] = c, cv, h
    return faulty, chord, chord_var, held


_FAULT_BLOCK = 32
#: Frame ranks whose values :meth:`Kalman._filter` lays out components-first at once.
_RANK_BLOCK = 64
#: Grid steps the output passes of :meth:`Kalman.estimate` handle at once.
_STEP_CHUNK = 1 << 15


def _speed_faults_block(gen_s, values, pos_var_m2, window_s):
    """:func:`speed_faults` of a block of senders: None when none is faulty."""
    n_senders, n_used = gen_s.shape
    valid = np.isfinite(gen_s)
    cols = values[:, :, [INDEX["x_m"], INDEX["y_m"], _SPEED]]
    have = np.isfinite(cols) & valid[:, :, None]
    if not have[valid].all():
        at = np.where(have, np.arange(n_used)[None, :, None], -1)
        at = np.maximum.accumulate(at, axis=1)
        rows = np.arange(n_senders)[:, None, None]
        held = cols[rows, np.maximum(at, 0), np.arange(3)]
        held[at < 0] = np.nan
        cols = held
    px, py, speed = cols[:, :, 0], cols[:, :, 1], cols[:, :, 2]
    if n_used < 2 or not valid.any():
        return None
    # j: one searchsorted over every sender's times laid end to end (padding at each
    # row's end, before the next row).
    g0 = np.nanmin(gen_s)
    span = np.nanmax(gen_s) - g0
    stride = span + 4.0 * window_s + 1.0
    offset = (np.arange(n_senders) * stride)[:, None]
    keys = np.where(valid, gen_s - g0, span + 2.0 * window_s) + offset
    query = np.where(valid, gen_s - g0 - window_s - 1e-9, 0.0) + offset
    j = np.searchsorted(keys.ravel(), query.ravel()).reshape(n_senders, n_used)
    j -= np.arange(n_senders)[:, None] * n_used
    j = np.minimum(j, np.arange(n_used)[None, :])
    # Distance the reported speeds cover, cumulative along each sender's frames.
    seg = 0.5 * (speed[:, 1:] + speed[:, :-1]) * np.diff(gen_s, axis=1)
    cum = np.zeros((n_senders, n_used))
    np.cumsum(np.nan_to_num(seg), axis=1, out=cum[:, 1:])
    rows = np.arange(n_senders)[:, None]
    covered = cum - cum[rows, j]
    dist = np.hypot(px - px[rows, j], py - py[rows, j])
    span_s = gen_s - gen_s[rows, j]
    var = pos_var_m2 + pos_var_m2[rows, j]
    with np.errstate(invalid="ignore", divide="ignore"):
        gate = SPEED_CHECK_SIGMAS * np.sqrt(var) + SPEED_CHECK_REL * np.maximum(dist, covered)
        faulty = (span_s > 0) & (np.abs(dist - covered) > gate)
        known = np.isfinite(speed) & np.isfinite(speed[rows, j])
        faulty &= known & np.isfinite(dist)
        if not faulty.any():
            return None
        chord = np.where(faulty, dist / span_s, np.nan)
        chord_var = np.where(faulty, var / span_s ** 2, np.nan)
    return faulty, chord, chord_var, speed


# Position-to-state process-noise entries (position row, state column) in _add_process_noise.
_CROSS_POS = np.array([0, 1, 0, 1, 0, 1, 0, 1])
_CROSS_COMP = np.array([3, 3, 5, 5, 2, 2, 4, 4])


def _add_process_noise(p: np.ndarray, x: np.ndarray, dt: np.ndarray, qa: float, qw: float,
                       qp: float) -> None:
    """Add, in place, the process noise over (S,) steps [s] to covariances (6, 6, S) of
    states (6, S): the jerk chain (PSD ``qa``) along the heading, the yaw-acceleration
    chain (PSD ``qw``) across it (scaled by speed) and a position random walk (``qp``)."""
    th, v = x[2], np.abs(x[3])
    ue, un = np.sin(th), np.cos(th)     # along-track unit vector (east, north)
    ne, nn = un, -ue                     # d(velocity direction) / d(theta)
    t1 = dt
    t2 = t1 * t1
    t3 = t2 * t1
    t4 = t3 * t1
    t5 = t4 * t1
    app, apv, apa = qa * t5 / 20, qa * t4 / 8, qa * t3 / 6
    qwv = qw * v
    cll, clt, clw = qwv * v * t5 / 20, qwv * t4 / 8, qwv * t3 / 6
    walk = qp * t1
    p[0, 0] += app * ue * ue + cll * ne * ne + walk
    p[1, 1] += app * un * un + cll * nn * nn + walk
    e = app * ue * un + cll * ne * nn
    p[0, 1] += e
    p[1, 0] += e
    cross = np.stack([ue * apv, un * apv, ue * apa, un * apa, ne * clt, nn * clt,
                      ne * clw, nn * clw])
    p[_CROSS_POS, _CROSS_COMP] += cross
    p[_CROSS_COMP, _CROSS_POS] += cross
    p[3, 3] += qa * t3 / 3
    e = qa * t2 / 2
    p[3, 5] += e
    p[5, 3] += e
    p[5, 5] += qa * t1
    p[2, 2] += qw * t3 / 3
    e = qw * t2 / 2
    p[2, 4] += e
    p[4, 2] += e
    p[4, 4] += qw * t1


def _rts(post, keep_p, keep_prior, keep_pp, keep_j, stepped, post_a, keep_pa, keep_ppa,
         stepped_a):
    """Rauch-Tung-Striebel means (the covariances are not needed for them); arrays
    frame-major, components-first: (K, 6, S), (K, 6, 6, S), (K, 10, S), (K, 2, S)."""
    smooth = post.copy()
    smooth_a = post_a.copy()
    eye = np.eye(6)
    for k in range(post.shape[0] - 2, -1, -1):
        nxt = stepped[k + 1]
        if nxt.any():
            pp = np.where(nxt[:, None, None], keep_pp[k + 1].transpose(2, 0, 1), eye)
            f = jacobian_matrix(keep_j[k + 1])
            # C = P_k F^T Pp^-1  <=>  C^T = Pp^-1 F P_k (Pp, P_k symmetric).
            ct = np.linalg.solve(pp, f @ keep_p[k].transpose(2, 0, 1))
            d = (smooth[k + 1] - keep_prior[k + 1]).T
            d[:, 2] = np.mod(d[:, 2] + math.pi, 2 * math.pi) - math.pi
            d = np.where(nxt[:, None], d, 0.0)
            gain = np.einsum("sji,sj->si", ct, d)
            smooth[k] = np.where(nxt, post[k] + gain.T, post[k])
        nxt_a = stepped_a[k + 1]
        c_a = np.where(nxt_a, keep_pa[k] / keep_ppa[k + 1], 0.0)
        smooth_a[k] = np.where(nxt_a, post_a[k] + c_a * (smooth_a[k + 1] - post_a[k]),
                               post_a[k])
    smooth[:, 2] = np.mod(smooth[:, 2] + math.pi, 2 * math.pi) - math.pi
    return smooth, smooth_a
