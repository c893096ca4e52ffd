"""Receiver-side estimators of lost BSMs: one sender's received frames in, its signals on a
10 Hz grid out (issue 5, items 1-3).

::

    rec = reconstruct(received, grid_s, "kalman:q_accel_mps3=1.5", mode="online")
    rec.values   # (n_senders, n_steps, len(SIGNALS)), rec.age_s  # (n_senders, n_steps)

Semantics. The online value at grid time ``t`` is the estimate of the sender's state *at
time t* from the frames with ``rx_time_s <= cutoff(t)`` and ``gen_time_s <= t`` (+1e-9 s);
which frames those are, and how late out-of-order frames are handled (online: ignored
when older than one already used, so no estimate goes backwards; offline: used), is
:mod:`predictor.reception`'s docstring. The offline mode (analysis plots only) may also use
frames after ``t``. Each signal is handled on its own where a frame lacks it (NaN): it is
NaN until first heard, and an estimator builds on that signal's available values only.
Heading is wrap-aware everywhere (differences modulo 360, output in [0, 360)). A sender
never heard gives all-NaN values and inf age. With no loss and grid times equal to the gen
times, every estimator returns the received values exactly.

Estimators (:data:`ESTIMATORS`):

* ``zoh`` (:class:`ZeroOrderHold`): each signal's last available value (the paper's).
* ``linear`` (:class:`Linear`): online, each signal extrapolated along the line through
  its last two available values (held while only one is known); offline, interpolated
  between the available values either side of ``t`` (extrapolated after the last one).
* ``kalman`` (:class:`predictor.kalman.Kalman`): a CTRA extended Kalman filter.

All are vectorized over senders: the bookkeeping and zoh / linear are whole-array gathers;
the Kalman filter loops over frame ranks, each step vectorized over senders.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError, InputError
from .estimator import Estimator
from .kalman import Kalman
from .reception import Frames, Received, Reconstruction, prepare
from .signals import INDEX

__all__ = ["ESTIMATORS", "Estimator", "Linear", "Kalman", "Received", "Reconstruction",
           "ZeroOrderHold", "parse_estimator", "reconstruct"]

_HEADING = INDEX["heading_deg"]


class ZeroOrderHold(Estimator):
    """Hold each signal's last available value (the paper's estimator). No parameters.
    Offline it is the same (it never looks ahead)."""

    name = "zoh"

    def estimate(self, frames: Frames) -> np.ndarray:
        newest = frames.newest_available()
        return _gather(frames.values, newest)


class Linear(Estimator):
    """Per signal, a straight line through two available values. No parameters.

    Online: through the last two available values, extrapolated to the grid time (held
    while only one is known). Offline: interpolated between the last available value at
    or before the grid time and the first one after it; after the last one, extrapolated
    as online. Heading differences are taken modulo 360 (the short way round). Nothing
    limits an extrapolation (speed may go negative in a long gap); use ``kalman`` for a
    model that stops a braking vehicle.
    """

    name = "linear"

    def estimate(self, frames: Frames) -> np.ndarray:
        newest = frames.newest_available()
        before = np.take_along_axis(frames.last_available(), np.maximum(newest - 1, 0), axis=1) \
            if frames.values.shape[1] else newest
        before = np.where(newest >= 1, before, -1)
        t = frames.grid_s[:, :, None]
        out = _line(frames, before, newest, t)
        if frames.mode == "offline":
            # The first available value after the step's newest frame (row last + 1).
            index = np.broadcast_to((frames.last + 1)[:, :, None], newest.shape)
            after = np.take_along_axis(frames.next_available(), index, axis=1)
            inner = _line(frames, newest, after, t)
            out = np.where((newest >= 0) & (after >= 0), inner, out)
        return out


def _line(frames: Frames, first: np.ndarray, second: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values at ``t`` (n_senders, n_steps, 1) on the line through the frames ``first`` and
    ``second`` (index arrays (n_senders, n_steps, n_signals), -1 none) per signal: NaN
    when ``second`` is -1 and ``first`` too; the value of the one known when one is -1."""
    v1 = _gather(frames.values, first)
    v2 = _gather(frames.values, second)
    gen = np.broadcast_to(frames.gen_s[:, :, None], frames.values.shape)
    g1 = _gather(gen, first)
    g2 = _gather(gen, second)
    diff = v2 - v1
    diff[..., _HEADING] = _wrap180(diff[..., _HEADING])
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = diff / (g2 - g1)
    out = v2 + slope * (t - g2)
    out = np.where(first >= 0, out, v2)
    out = np.where(second >= 0, out, v1)
    out[..., _HEADING] = np.mod(out[..., _HEADING], 360.0)
    return out


def _gather(per_frame: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``per_frame[s, index[s, j, i], i]`` for (n_senders, n_used, n_signals) and an index
    array (n_senders, n_steps, n_signals); NaN where the index is -1."""
    if per_frame.shape[1] == 0:
        return np.full(index.shape, np.nan)
    got = np.take_along_axis(per_frame, np.maximum(index, 0), axis=1)
    return np.where(index >= 0, got, np.nan)


def _wrap180(deg: np.ndarray) -> np.ndarray:
    """Angles [deg] wrapped to [-180, 180)."""
    return np.mod(deg + 180.0, 360.0) - 180.0


ESTIMATORS: dict[str, type[Estimator]] = {
    cls.name: cls for cls in (ZeroOrderHold, Linear, Kalman)}
"""Estimator name -> class."""


def parse_estimator(spec: str) -> Estimator:
    """The estimator of a spec ``name[:param=value,...]``, e.g. ``"kalman:q_accel_mps3=2"``.

    Raises :class:`ConfigError` (one line) for an unknown name or parameter, a value that
    is not a number, or a value out of range.
    """
    if not isinstance(spec, str):
        raise ConfigError(f"an estimator spec must be a string, got {type(spec).__name__}")
    name, _, rest = spec.strip().partition(":")
    name = name.strip()
    if name not in ESTIMATORS:
        raise ConfigError(f"unknown estimator {name!r} in {spec!r}; known: "
                          f"{', '.join(sorted(ESTIMATORS))}")
    cls = ESTIMATORS[name]
    allowed = cls.param_names()
    params: dict[str, float] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))) if rest.strip() else ():
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq:
            raise ConfigError(f"{name}: expected param=value, got {item!r} in {spec!r}")
        if key not in allowed:
            raise ConfigError(f"{name}: unknown parameter {key!r}; allowed: "
                              f"{', '.join(allowed) if allowed else 'none'}")
        if key in params:
            raise ConfigError(f"{name}: parameter {key!r} given twice in {spec!r}")
        try:
            params[key] = float(text)
        except ValueError:
            raise ConfigError(f"The {key!r} parameter of {cls.__name__} must be a float. Got "
                              f"{text.strip()!r} instead.") from None
    return cls(**params).validate()


def reconstruct(received: Received, grid_s, estimator: str | Estimator = "zoh", *,
                mode: str = "online", cutoff_s=None) -> Reconstruction:
    """Reconstruct every sender's signals on a grid.

    Args:
        received: the frames one receiver got (:class:`Received`).
        grid_s: (n_steps,) shared or (n_senders, n_steps) grid times [s], non-decreasing per
            sender: the times whose state is wanted.
        estimator: a name (``"zoh"``, ``"linear"``, ``"kalman"``), a spec string
            (:func:`parse_estimator`) or an :class:`Estimator`.
        mode: ``"online"`` (causal) or ``"offline"`` (may use later frames; plots only).
        cutoff_s: online only: broadcastable to the grid's (n_senders, n_steps), >= grid
            (inf allowed): when each estimate is formed; it may use only frames with
            ``rx_time_s <= cutoff_s`` and ``gen_time_s <= grid time`` (+1e-9 s). Default:
            the grid itself.

    Returns:
        :class:`Reconstruction` with values (n_senders, n_steps, len(SIGNALS)) and
        age_s (n_senders, n_steps).
    """
    if not isinstance(received, Received):
        raise InputError(f"received must be a predictor.Received, got "
                         f"{type(received).__name__}")
    est = _resolve(estimator)
    if mode not in ("online", "offline"):
        raise ConfigError(f"mode must be 'online' or 'offline', got {mode!r}")
    n_senders = received.n_senders
    grid = np.asarray(grid_s, dtype=np.float64)
    if grid.ndim == 1:
        grid = np.broadcast_to(grid, (n_senders, grid.size))
    if grid.ndim != 2 or grid.shape[0] != n_senders:
        raise InputError(f"grid_s must have shape (n_steps,) or (n_senders, n_steps) = "
                         f"({n_senders}, n_steps), got {np.shape(grid_s)}")
    if not np.isfinite(grid).all():
        raise InputError("grid_s must be finite, got NaN or inf")
    if grid.shape[1] > 1 and (np.diff(grid, axis=1) < 0).any():
        raise InputError("grid_s must be non-decreasing along each sender's steps")
    grid = np.ascontiguousarray(grid)
    cutoff = None
    if mode == "online":
        if cutoff_s is None:
            cutoff = grid
        else:
            try:
                cutoff = np.broadcast_to(np.asarray(cutoff_s, dtype=np.float64), grid.shape)
            except ValueError:
                raise InputError(f"cutoff_s must broadcast to the grid's shape {grid.shape}, "
                                 f"got {np.shape(cutoff_s)}") from None
            if np.isnan(cutoff).any():
                raise InputError("cutoff_s must not contain NaN")
            low = cutoff < grid - 1e-9
            if low.any():
                s, j = np.argwhere(low)[0]
                raise InputError(f"cutoff_s must be >= grid_s, got cutoff {cutoff[s, j]!r} "
                                 f"< grid {grid[s, j]!r} at sender {s}, step {j}")
    elif cutoff_s is not None:
        raise ConfigError("cutoff_s applies to mode='online' only (offline uses every frame)")
    frames = prepare(received, grid, cutoff, mode)
    values = est.estimate(frames)
    return Reconstruction(grid, values, frames.age_s())


def _resolve(estimator) -> Estimator:
    if isinstance(estimator, Estimator):
        return estimator.validate()
    if isinstance(estimator, str):
        return parse_estimator(estimator)
    raise ConfigError(f"estimator must be a name, a spec string or an Estimator, got "
                      f"{type(estimator).__name__}")

