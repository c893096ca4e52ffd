"""The BSM signals every estimator and predictor works on, in one fixed order.

Arrays of per-sample values have these as their last axis. Units are SI as in the names;
positions are a local ENU frame (east, north) [m]; heading is J2735's, degrees clockwise
from north, in [0, 360); steering wheel angle positive to the right [deg]; yaw rate
positive clockwise [deg/s]; accelerations forward / right positive [m/s^2]. NaN means
unavailable (J2735's "unavailable" values, or never received).
"""

from __future__ import annotations

__all__ = ["SIGNALS", "INDEX", "DT_S", "HISTORY", "HORIZON", "ANGLE_SIGNALS"]

SIGNALS: tuple[str, ...] = (
    "x_m",                 # ENU east [m]
    "y_m",                 # ENU north [m]
    "speed_mps",           # [m/s]
    "heading_deg",         # clockwise from north [deg], wraps at 360
    "steering_wheel_deg",  # positive right [deg]
    "yaw_rate_dps",        # positive clockwise [deg/s]
    "accel_lon_mps2",      # forward positive [m/s^2]
    "accel_lat_mps2",      # right positive [m/s^2]
)
"""Signal names, in the order of the last axis of every per-sample array."""

INDEX: dict[str, int] = {name: i for i, name in enumerate(SIGNALS)}
"""Signal name -> position in :data:`SIGNALS`."""

ANGLE_SIGNALS: frozenset[str] = frozenset({"heading_deg"})
"""Signals that wrap at 360 deg (differences and errors are taken modulo 360)."""

DT_S = 0.1
"""The BSM period and the grid step of every series [s] (10 Hz)."""

HISTORY = 16
"""Samples of history in a prediction window: 15 differences (the paper's delay line)."""

HORIZON = 10
"""Prediction steps of 0.1 s (the paper's S_m = 10, i.e. 1 s ahead)."""
