"""Benchmark: how long ``v2v`` and ``import j2735`` take to start, as the user types them.

Each command runs in a process of its own and is timed on the wall clock, median of N
runs, the commands taken in turn in every round so the machine's noise falls on all alike:

* ``v2v bsm decode HEX`` (one frame) with a warm cache, and with a cold one (a fresh
  cache folder through ``V2V_CACHE`` every run: the modules are parsed and written);
* ``v2v --help`` and ``python -c "import j2735"``;
* the baselines: the bare interpreter, ``import asn1tools, numpy``, and that plus the
  uncached parse and compile of our modules (about what every start cost before the cache);
* with ``--before PYTHON``, the same commands of another install (e.g. main's venv), for
  before/after ratios from one run.

Target: the warm ``v2v bsm decode`` at most 0.3 s (exit status 1 if not). It times the
installed package (``pip install -e .``). Usage, from the repository root::

    python -m bench.startup [--runs 11] [--before ../main/.venv/bin/python]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 0.3
#: A real BSM with a Part II safety extension (40 path-history bytes), the README's example.
FRAME = ("0014505767567edddfa3e68037e116658105b0da9414000070f402b0fd630fa1007f82800000000000a5c0"
         "1001844ee7040dbf2014904853d058fbf201e984d16505bcbee02ac0563130563bdb04001aa1ed00")
UNCACHED = ("import asn1tools, numpy; from asn import module_paths; "
            "asn1tools.compile_files([str(p) for p in module_paths()], 'uper')")


def v2v_command(python: str) -> list[str]:
    """``v2v`` as the user types it: the console script beside `python`, else ``-m``."""
    script = Path(python).with_name("v2v")
    return [str(script)] if script.is_file() else [python, "-m", "sim.cli"]


def run_once(argv: list[str], cache: Path, cwd: Path) -> float:
    """Wall-clock seconds of one run of `argv` with `cache` as its cache folder."""
    env = {**os.environ, "V2V_CACHE": str(cache)}
    started = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE)
    elapsed = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)[:80]} failed ({done.returncode}): "
                         f"{done.stderr.decode(errors='replace')[-400:]}")
    return elapsed


def commands(python: str, label: str) -> dict[str, tuple[list[str], str]]:
    """name -> (argv, cache kind: warm or cold) of the commands timed for one install."""
    v2v = v2v_command(python)
    return {f"{label}v2v bsm decode HEX (warm cache)": ([*v2v, "bsm", "decode", FRAME], "warm"),
            f"{label}v2v --help": ([*v2v, "--help"], "warm"),
            f"{label}python -c 'import j2735'": ([python, "-c", "import j2735"], "warm")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=11, help="runs of each command (11)")
    parser.add_argument("--before", metavar="PYTHON",
                        help="the interpreter of another install of v2vsim to time too")
    args = parser.parse_args()
    python = sys.executable
    timed = {
        "python -c pass (interpreter start)": ([python, "-c", "pass"], "warm"),
        "python -c 'import asn1tools, numpy'": ([python, "-c", "import asn1tools, numpy"],
                                                "warm"),
        "  + uncached parse and compile": ([python, "-c", UNCACHED], "warm"),
        **commands(python, ""),
        "v2v bsm decode HEX (cold cache)": ([*v2v_command(python), "bsm", "decode", FRAME],
                                            "cold"),
    }
    if args.before:
        timed.update(commands(args.before, "before: "))
    times: dict[str, list[float]] = {name: [] for name in timed}
    with tempfile.TemporaryDirectory(prefix="v2v-startup-") as tmp:
        # A neutral working folder: `-m sim.cli` of another install must not find ours.
        work, warm = Path(tmp) / "work", Path(tmp) / "warm"
        work.mkdir()
        run_once(timed["v2v bsm decode HEX (warm cache)"][0], warm, work)  # fills it
        for number in range(args.runs):
            for name, (argv, kind) in timed.items():
                cache = warm if kind == "warm" else Path(tmp) / f"cold-{number}"
                times[name].append(run_once(argv, cache, work))
    median = {name: statistics.median(values) for name, values in times.items()}
    start = median["python -c pass (interpreter start)"]
    uncached = median["  + uncached parse and compile"]
    print(f"{args.runs} runs each, median wall clock; v2v = {' '.join(v2v_command(python))}")
    if hasattr(os, "getloadavg"):  # others' work on the machine slows every start alike
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        print("(PYTHONDONTWRITEBYTECODE is set: every start compiles v2vsim's sources)")
    print(f"{'command':<48} {'median s':>9} {'/ python':>9} {'/ uncached':>11}")
    for name, value in median.items():
        print(f"{name:<48} {value:9.3f} {value / start:9.1f} {value / uncached:11.2f}")
    if args.before:
        for name in commands(python, ""):
            print(f"after / before, {name}: {median[name] / median['before: ' + name]:.2f}")
    decode = median["v2v bsm decode HEX (warm cache)"]
    met = decode <= TARGET_S
    print(f"target: v2v bsm decode HEX with a warm cache <= {TARGET_S} s: {decode:.3f} s, "
          f"{'met' if met else 'NOT met'}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
