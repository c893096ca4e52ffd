"""Prediction error metrics with scenario-bootstrap intervals: one tidy table for all models.

Errors are taken in the host frame of each window (:meth:`predictor.Windows.host_frame`):
``longitudinal`` along the host's heading, ``lateral`` across it (left positive), predicted
minus true, at each step k = 1..HORIZON (0.1 .. 1.0 s).

:func:`score` gives one row per model x step x axis, where axis is ``longitudinal``,
``lateral`` or ``2d`` (the displacement, the Euclidean norm of both):

* ``p90_abs_m``: the 90th percentile of the absolute error (the paper's Figures 6 and 7;
  for ``2d`` of the displacement), ``inverted_cdf`` (an observed error, no interpolation);
* ``rmse_m``: root mean square error (for ``2d``: ``sqrt(mean(lon^2 + lat^2))``, the 2-D
  RMSE);
* ``mean_abs_m``: the mean absolute error (for ``2d``: the mean displacement at step k, so
  ADE is its mean over the steps and FDE its value at the last step);
* ``n``: windows with a finite error; ``*_lo_m`` / ``*_hi_m``: the bootstrap 95% interval.

:func:`score_summary` gives one row per model: ADE and FDE [m] with their intervals.

The bootstrap resamples *scenarios* with replacement (windows of one scenario are
correlated), ``n_boot`` times from ``numpy.random.default_rng(seed)``; each replicate
weights every window by how often its scenario was drawn, so all replicates are computed
at once; intervals are the 2.5 and 97.5 percentiles of the replicates.
"""

from __future__ import annotations

import warnings

import numpy as np
import pyarrow as pa

from .errors import ConfigError, InputError
from .signals import HORIZON
from .windows import Windows

__all__ = ["AXES", "METRICS_SCHEMA", "SUMMARY_SCHEMA", "errors_host", "score",
           "score_summary"]

AXES = ("longitudinal", "lateral", "2d")
"""The axes of :func:`score`'s rows."""

METRICS_SCHEMA = pa.schema([
    pa.field("model", pa.string(), nullable=False),
    pa.field("step", pa.int32(), nullable=False),         # 1..HORIZON (x 0.1 s)
    pa.field("axis", pa.string(), nullable=False),        # one of AXES
    pa.field("p90_abs_m", pa.float64()),
    pa.field("p90_lo_m", pa.float64()),
    pa.field("p90_hi_m", pa.float64()),
    pa.field("rmse_m", pa.float64()),
    pa.field("rmse_lo_m", pa.float64()),
    pa.field("rmse_hi_m", pa.float64()),
    pa.field("mean_abs_m", pa.float64()),
    pa.field("n", pa.int64(), nullable=False),
])
"""Columns of :func:`score`'s table (``metrics.parquet``)."""

SUMMARY_SCHEMA = pa.schema([
    pa.field("model", pa.string(), nullable=False),
    pa.field("ade_m", pa.float64()),
    pa.field("ade_lo_m", pa.float64()),
    pa.field("ade_hi_m", pa.float64()),
    pa.field("fde_m", pa.float64()),
    pa.field("fde_lo_m", pa.float64()),
    pa.field("fde_hi_m", pa.float64()),
    pa.field("n", pa.int64(), nullable=False),
])
"""Columns of :func:`score_summary`'s table (``summary.parquet``)."""

_LEVEL = 0.95
_Q = 0.9


def errors_host(prediction: np.ndarray, windows: Windows) -> np.ndarray:
    """(n, HORIZON, 2) prediction errors (predicted minus true) in the host frame:
    (longitudinal, lateral) [m]. `prediction`: (n, HORIZON, 2) ENU."""
    pred = np.asarray(prediction, dtype=float)
    if pred.shape != (len(windows), HORIZON, 2):
        raise InputError(f"a prediction must have shape ({len(windows)}, {HORIZON}, 2), "
                         f"got {pred.shape}")
    return np.stack(windows.host_frame(pred), axis=-1) - windows.future_host()


def _check(predictions, windows, n_boot) -> None:
    if not isinstance(predictions, dict) or not predictions:
        raise InputError("predictions must be a non-empty dict {model name: (n, 10, 2) array}")
    if windows.future is None:
        raise InputError("these windows have no future (truth) positions to score against")
    if not (isinstance(n_boot, (int, np.integer)) and not isinstance(n_boot, bool)
            and n_boot >= 0):
        raise ConfigError(f"The 'n_boot' parameter of score must be an int in the range "
                          f"[0, inf). Got {n_boot!r} instead.")


def _draws(windows: Windows, seed, n_boot: int) -> tuple[np.ndarray, np.ndarray]:
    """(counts (n_boot, n_scenarios) int32: how often each scenario was drawn in each
    replicate; code (n,) int: each window's scenario)."""
    _, code = np.unique(windows.scenario_id.astype(str), return_inverse=True)
    n_scen = int(code.max()) + 1 if len(code) else 0
    if n_boot == 0 or n_scen == 0:
        return np.zeros((n_boot, max(n_scen, 1)), np.int32), code
    rng = np.random.default_rng(seed)
    draws = rng.integers(n_scen, size=(n_boot, n_scen))
    flat = draws + n_scen * np.arange(n_boot)[:, None]
    counts = np.bincount(flat.ravel(), minlength=n_boot * n_scen).reshape(n_boot, n_scen)
    return counts.astype(np.int32), code


def _weighted_mean(values: np.ndarray, counts: np.ndarray, code: np.ndarray) -> np.ndarray:
    """(B, C) means of the columns of `values` (n, C), NaN ignored, each window weighted by
    its scenario's count in each replicate (row of `counts`, (B, n_scenarios))."""
    ok = np.isfinite(values)
    n_scen = counts.shape[1]
    # per-scenario sums first: (n_scenarios, C), then one small matrix product
    num = np.zeros((n_scen, values.shape[1]))
    den = np.zeros((n_scen, values.shape[1]))
    np.add.at(num, code, np.where(ok, values, 0.0))
    np.add.at(den, code, ok.astype(float))
    num, den = counts @ num, counts @ den
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1), np.nan)


def _weighted_quantile(values: np.ndarray, counts: np.ndarray, code: np.ndarray,
                       q: float) -> np.ndarray:
    """(B, C) inverted-cdf q-quantiles of the columns of `values` (n, C), NaN ignored,
    weights as in :func:`_weighted_mean`: the quantile of the resampled windows."""
    out = np.full((counts.shape[0], values.shape[1]), np.nan)
    if values.shape[0] == 0:
        return out
    for c in range(values.shape[1]):
        col = values[:, c]
        ok = np.isfinite(col)
        if not ok.any():
            continue
        order = np.flatnonzero(ok)[np.argsort(col[ok], kind="stable")]
        cum = np.cumsum(counts[:, code[order]], axis=1, dtype=np.int32)  # (B, n_ok)
        total = cum[:, -1]
        k = np.minimum((cum < q * total[:, None]).sum(axis=1), len(order) - 1)
        out[:, c] = np.where(total > 0, col[order][k], np.nan)
    return out


def _interval(replicates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of (B, C) replicates; NaN where there are none."""
    if replicates.shape[0] == 0:
        nan = np.full(replicates.shape[1], np.nan)
        return nan, nan
    with warnings.catch_warnings():  # all-NaN columns (nothing to score) give NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        lo, hi = np.nanquantile(replicates, [(1 - _LEVEL) / 2, (1 + _LEVEL) / 2], axis=0)
    return lo, hi


def score(predictions: dict[str, np.ndarray], windows: Windows, *, seed=0,
          n_boot: int = 200) -> pa.Table:
    """Per-step error metrics of every model on `windows` (see the module docstring).

    Parameters
    ----------
    predictions : dict model name -> (n, HORIZON, 2) ENU positions [m]
    windows : Windows with ``future``
    seed : int or None
        Seed of the bootstrap generator.
    n_boot : int >= 0
        Bootstrap replicates (0: no intervals, NaN).

    Returns
    -------
    pyarrow.Table in :data:`METRICS_SCHEMA`, rows model x step x axis.
    """
    _check(predictions, windows, n_boot)
    counts, code = _draws(windows, seed, n_boot)
    one = (np.ones((1, 1), np.int32), np.zeros(len(windows), np.int64))
    rows: dict[str, list] = {name: [] for name in METRICS_SCHEMA.names}
    for model, prediction in predictions.items():
        err = errors_host(prediction, windows)                       # (n, H, 2)
        absolute = np.concatenate([np.abs(err[..., 0]), np.abs(err[..., 1]),
                                   np.hypot(err[..., 0], err[..., 1])], axis=1)  # (n, 3H)
        squared = np.concatenate([err[..., 0] ** 2, err[..., 1] ** 2,
                                  err[..., 0] ** 2 + err[..., 1] ** 2], axis=1)
        p90 = _weighted_quantile(absolute, *one, _Q)[0]
        p90_lo, p90_hi = _interval(_weighted_quantile(absolute, counts, code, _Q))
        rmse = np.sqrt(_weighted_mean(squared, *one)[0])
        rmse_lo, rmse_hi = _interval(np.sqrt(_weighted_mean(squared, counts, code)))
        mean_abs = _weighted_mean(absolute, *one)[0]
        n = np.isfinite(absolute).sum(axis=0)
        for c in range(3 * HORIZON):
            axis, step = AXES[c // HORIZON], c % HORIZON + 1
            for name, value in (("model", model), ("step", step), ("axis", axis),
                                ("p90_abs_m", p90[c]), ("p90_lo_m", p90_lo[c]),
                                ("p90_hi_m", p90_hi[c]), ("rmse_m", rmse[c]),
                                ("rmse_lo_m", rmse_lo[c]), ("rmse_hi_m", rmse_hi[c]),
                                ("mean_abs_m", mean_abs[c]), ("n", int(n[c]))):
                rows[name].append(value)
    return pa.table(rows, schema=METRICS_SCHEMA)


def score_summary(predictions: dict[str, np.ndarray], windows: Windows, *, seed=0,
                  n_boot: int = 200) -> pa.Table:
    """ADE (mean over windows of the mean displacement over the HORIZON steps) and FDE (mean
    displacement at the last step) [m] of every model, with scenario-bootstrap 95% intervals;
    windows with a non-finite prediction are left out. :data:`SUMMARY_SCHEMA`."""
    _check(predictions, windows, n_boot)
    counts, code = _draws(windows, seed, n_boot)
    one = (np.ones((1, 1), np.int32), np.zeros(len(windows), np.int64))
    rows: dict[str, list] = {name: [] for name in SUMMARY_SCHEMA.names}
    for model, prediction in predictions.items():
        err = errors_host(prediction, windows)
        dist = np.hypot(err[..., 0], err[..., 1])                   # (n, H)
        both = np.stack([dist.mean(axis=1), dist[:, -1]], axis=1)   # NaN if any step is
        point = _weighted_mean(both, *one)[0]
        lo, hi = _interval(_weighted_mean(both, counts, code))
        for name, value in (("model", model), ("ade_m", point[0]), ("ade_lo_m", lo[0]),
                            ("ade_hi_m", hi[0]), ("fde_m", point[1]), ("fde_lo_m", lo[1]),
                            ("fde_hi_m", hi[1]), ("n", int(np.isfinite(both[:, 0]).sum()))):
            rows[name].append(value)
    return pa.table(rows, schema=SUMMARY_SCHEMA)
