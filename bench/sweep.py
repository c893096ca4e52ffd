"""Benchmark: the default packet-drop sweep (issue 7), training included, on this machine.

1. The whole default sweep (``v2v sweep`` with no arguments) into a fresh folder, with a
   fresh model cache, on all cores: wall time, time to prepare (data, training), the
   seconds per stage summed over the units (channel, decode, estimate, windows, predict,
   metrics; encoding is once per worker) and the worker set-up.
2. The speed-up from 1 to 2 workers: the same ``--units`` units (default 24), each run in
   a fresh folder with the model cache of step 1, timed from the first unit to the last.

Targets: the default sweep in under 10 minutes on 2 cores; at least 1.7x from 1 to 2
workers. Usage::

    python bench/sweep.py [--units 24] [--skip-full] [--config FILE.toml]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script: make the packages importable
    sys.path.insert(0, str(ROOT))

from sim.sweep import load_config, run_sweep, units  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", help="a sweep config (default: the default sweep)")
    parser.add_argument("--units", type=int, default=24, help="units for the speed-up")
    parser.add_argument("--skip-full", action="store_true",
                        help="only the speed-up (reuses a warm model cache)")
    parser.add_argument("--keep", help="keep the full sweep's folder here")
    parser.add_argument("--cache", help="model cache to use (default: a fresh one, so that "
                                        "training is timed)")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="v2v-bench-sweep-"))
    config = load_config(args.config)
    ok = True
    try:
        cache = Path(args.cache).expanduser() if args.cache else work / "cache"
        config = replace(config, cache=str(cache))
        if not args.skip_full:
            out = Path(args.keep) if args.keep else work / "full"
            started = time.perf_counter()
            summary = run_sweep(config, out, workers=2, quiet=True)
            wall = time.perf_counter() - started
            met = wall < 600
            ok &= met
            print(f"default sweep: {summary['units']} units, wall {wall:.0f} s (target < 600 s: "
                  f"{'met' if met else 'NOT met'}); prepare {summary['prepare_s']:.0f} s "
                  f"(training {json.dumps(summary['train_s'])}), units {summary['run_s']:.0f} s, "
                  f"worker set-up {summary['worker_setup_s']:.0f} s")
            total = sum(summary["stages_s"].values())
            print("  stage seconds summed over units: " + ", ".join(
                f"{k} {v:.1f} ({v / total:.0%})" for k, v in summary["stages_s"].items()))
        else:  # warm the cache: training happens in prepare
            run_sweep(replace(config, drop_rates=(0.0,), seeds=config.seeds[:1]),
                      work / "warm", workers=1, quiet=True, figures=False)
        subset = units(config)[:args.units]
        rates = tuple(sorted({u.rate for u in subset}))
        seeds = tuple(sorted({u.seed for u in subset}))
        small = replace(config, drop_rates=rates, seeds=seeds)
        n = len(units(small))
        times = {}
        for workers in (1, 2):
            out = work / f"w{workers}"
            shutil.rmtree(out, ignore_errors=True)
            summary = run_sweep(small, out, workers=workers, quiet=True, figures=False)
            times[workers] = summary["run_s"]
        speedup = times[1] / times[2]
        met = speedup >= 1.7
        ok &= met
        print(f"speed-up on {n} units: 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s: "
              f"{speedup:.2f}x (target >= 1.7x: {'met' if met else 'NOT met'})")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
