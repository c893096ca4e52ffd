"""Benchmark: how well could the paper's NARX and RNN predict 0.1 s ahead at all, given
exactly their inputs? (Issue 6: the paper's networks against its kinematic model at steps
1 and 2.)

On the windows of ``bench/synthetic_targets.py`` (default synthetic set, ideal channel,
histories as decoded at the host), a least-squares fit of the next longitudinal and lateral
difference from each network's inputs after the paper's preprocessing (dead band,
differences; fitted on the training split's windows, scored on the held-out cut-in windows)
gives the step-1 P90 |error| a linear reading of those inputs reaches, next to the paper's
kinematic model (equation (1)). Rows:

* ``own``: the network's own 15 past differences;
* ``paper inputs``: those and its exogenous inputs' 15 past differences (NARX: yaw rate,
  heading, speed, longitudinal acceleration; RNN: steering wheel angle, yaw rate, heading);
* ``+ speed x sin(heading - host heading)``: the lateral rate the kinematic model
  integrates (speed and the heading as values: neither reaches the paper's RNN).

Usage::

    python bench/paper_inputs.py [--cache ~/.cache/v2vsim] [--deadband on|off]
"""

from __future__ import annotations

import argparse

import numpy as np
from synthetic_targets import held_out  # puts the repository on sys.path (bench/shared.py)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cache", default="~/.cache/v2vsim", help="data and model cache")
    parser.add_argument("--deadband", choices=("on", "off"), default="on")
    args = parser.parse_args()
    args.sensor = "none"

    from predictor import INDEX
    from predictor.kinematic import Kinematic
    from predictor.metrics import errors_host
    from predictor.paper import COLUMNS, DELAY, NARX_EXOG, RNN_EXOG, features, raw_series
    from predictor.preprocess import Preprocessing, wrap
    from sim.dataset import read_dataset
    from sim.sweep.prepare import _training_windows

    ctx, windows = held_out(args, predictors=("kinematic",))
    test = windows.subset(windows.lane_change)
    fit, split = _training_windows(read_dataset(ctx.prepared.dataset), ctx.config, False)
    train = fit.subset(split["train"])
    pre = Preprocessing(deadband=args.deadband == "on")

    def inputs(w, own, exog, rate):
        f = features(raw_series(w, True), pre)
        cols = [COLUMNS.index(own)] + [COLUMNS.index(s) for s in exog]
        x = [f[:, :DELAY, cols].reshape(len(w), -1)]
        if rate:
            rel = np.radians(wrap(w.host_pose[:, None, 2] - w.history[:, 1:, INDEX["heading_deg"]],
                                  360.0))
            x.append(w.history[:, 1:, INDEX["speed_mps"]] * np.sin(rel) * 0.1)
        x = np.concatenate(x + [np.ones((len(w), 1))], axis=1)
        return x, f[:, DELAY, COLUMNS.index(own)]

    kin = np.abs(errors_host(Kinematic().predict(test), test))[:, 0]
    print(f"\n{len(test)} held-out cut-in windows, dead band {args.deadband}; step-1 P90 "
          f"|error| [mm] (kinematic: longitudinal {np.percentile(kin[:, 0], 90) * 1e3:.2f}, "
          f"lateral {np.percentile(kin[:, 1], 90) * 1e3:.2f})")
    for axis, own, exog in (("longitudinal", "x_host_m", NARX_EXOG),
                            ("lateral", "y_host_m", RNN_EXOG)):
        rows = [("own", (), False), ("paper inputs", exog, False)]
        if axis == "lateral":
            rows.append(("paper inputs + speed x sin(heading - host heading)", exog, True))
        for label, names, rate in rows:
            x, y = inputs(train, own, names, rate)
            coef = np.linalg.lstsq(x, y, rcond=None)[0]
            xt, yt = inputs(test, own, names, rate)
            p90 = np.percentile(np.abs(xt @ coef - yt), 90) * 1e3
            print(f"  {axis:12s} {label:52s} {p90:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
