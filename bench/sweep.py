"""Benchmark: the default packet-drop sweep, training included, as a user types it.

1. ``v2v sweep`` (the default sweep) into a fresh folder with a fresh model cache, on
   all cores: wall time of the command, and from its ``timings.json`` the time to prepare
   (data, training windows, training), the seconds per stage summed over the units
   (channel, decode, estimate, windows, predict, metrics) and the worker set-up.
2. With ``--baseline REV``: the same command, same configuration, run by the code of git
   revision REV (a temporary worktree) just before, so the two wall times are a ratio
   measured in one run; the two ``results.parquet`` files are compared byte for byte.
3. The speed-up from 1 to 2 workers: the same ``--units`` units (default 24), each run in
   a fresh folder with the model cache of step 1, timed from the first unit to the last.

Targets: the default sweep in at most 5 minutes on 2 cores; results byte-identical to the
baseline's; at least 1.8x from 1 to 2 workers. Exits 1 when one is missed. Usage::

    python -m bench.sweep [--baseline REV] [--units 24] [--skip-full] [--config FILE.toml]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench.shared import ROOT, revision_tree, v2v_command
from sim.sweep import load_config, run_sweep, units

FULL_TARGET_S = 300.0
SPEEDUP_TARGET = 1.8


def _timed_sweep(code: Path, config: Path, out: Path, numba_cache: Path) -> float:
    """Wall seconds of ``v2v sweep --config CONFIG --out OUT -q`` run by the packages in
    folder ``code`` (first on the path: the command's own import), with a fresh numba
    cache (the Kalman kernel compiles as after an install)."""
    command = v2v_command("sweep", "--config", str(config), "--out", str(out), "-q")
    started = time.perf_counter()
    done = subprocess.run(command, cwd=code, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(numba_cache)})
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"the sweep in {code} failed ({done.returncode}):\n"
                         f"{done.stderr[-2000:]}")
    return wall


def _config_file(base: Path | None, cache: Path, path: Path) -> Path:
    """A sweep config: ``base``'s keys (none: the default sweep) with the model cache at
    ``cache``."""
    text = base.read_text(encoding="utf-8") if base else ""
    path.write_text(f"cache = {str(cache)!r}\n" + text, encoding="utf-8")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, help="a sweep config (default: the default "
                                                    "sweep); it must not set 'cache'")
    parser.add_argument("--baseline", metavar="REV",
                        help="also run the sweep with the code of this git revision")
    parser.add_argument("--units", type=int, default=24, help="units for the speed-up")
    parser.add_argument("--skip-full", action="store_true",
                        help="only the speed-up (reuses a warm model cache)")
    parser.add_argument("--keep", help="keep the full sweep's folder here")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="v2v-bench-sweep-"))
    ok = True
    try:
        cache = work / "cache"
        config = replace(load_config(args.config), cache=str(cache))
        if not args.skip_full:
            walls = {}
            if args.baseline:
                with revision_tree(args.baseline, work / "baseline-code") as tree:
                    walls["baseline"] = _timed_sweep(
                        tree, _config_file(args.config, work / "cache-baseline",
                                           work / "baseline.toml"), work / "baseline",
                        work / "numba-baseline")
                print(f"baseline ({args.baseline}) default sweep: wall "
                      f"{walls['baseline']:.0f} s", flush=True)
            out = Path(args.keep) if args.keep else work / "full"
            walls["now"] = _timed_sweep(ROOT, _config_file(args.config, cache,
                                                           work / "now.toml"), out,
                                        work / "numba-now")
            summary = json.loads((out / "timings.json").read_text())
            met = walls["now"] <= FULL_TARGET_S
            ok &= met
            ratio = (f", {walls['now'] / walls['baseline']:.2f}x the baseline's"
                     if "baseline" in walls else "")
            print(f"default sweep: {summary['units']} units, wall {walls['now']:.0f} s"
                  f"{ratio} (target <= {FULL_TARGET_S:.0f} s: {'met' if met else 'NOT met'}); "
                  f"prepare {summary['prepare_s']:.0f} s (training "
                  f"{json.dumps(summary['train_s'])}), units {summary['run_s']:.0f} s, "
                  f"worker set-up {summary['worker_setup_s']:.0f} s")
            total = sum(summary["stages_s"].values())
            print("  stage seconds summed over units: " + ", ".join(
                f"{k} {v:.1f} ({v / total:.0%})" for k, v in summary["stages_s"].items()))
            if "baseline" in walls:
                same = ((out / "results.parquet").read_bytes()
                        == (work / "baseline" / "results.parquet").read_bytes())
                ok &= same
                print(f"  results.parquet against the baseline's: "
                      f"{'byte-identical' if same else 'DIFFERENT'}")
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
        met = speedup >= SPEEDUP_TARGET
        ok &= met
        print(f"speed-up on {n} units: 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s: "
              f"{speedup:.2f}x (target >= {SPEEDUP_TARGET}x: {'met' if met else 'NOT met'})")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
