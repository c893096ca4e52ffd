"""Benchmark: ``v2v train`` as a user types it, on a quiet machine and beside a busy process.

Times the command itself (a subprocess of the installed ``v2v``, wall clock), not a call
inside this process, so the thread plan the command chooses is what is measured:

1. ``v2v train --data DIR --model paper --seed 1 --out M`` on a quiet machine;
2. the same command while one other process keeps a core busy (a Python spin loop);
3. the weights of both runs compared byte for byte (the thread plan must not change them).

DIR is the default synthetic set (``v2v scenarios generate --seed 1``, made in a temporary
folder unless ``--data DIR``). Targets: (1) at most 3 minutes on 2 cores; (2) no slower
than 1.5x (1). Exits 1 when a target is missed. Usage::

    python -m bench.train [--data DIR] [--model paper]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

QUIET_TARGET_S = 180.0
BUSY_RATIO_TARGET = 1.5


def v2v() -> list[str]:
    """The command line of the installed ``v2v`` (the console script beside this
    interpreter)."""
    script = Path(sys.executable).with_name("v2v")
    if not script.is_file():
        raise SystemExit(f"{script} not found: install the project (pip install -e .)")
    return [str(script)]


def timed(command: list[str]) -> float:
    """Wall seconds of ``command`` (its output discarded; a failure stops the bench)."""
    started = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n"
                         f"{done.stderr[-2000:]}")
    return time.perf_counter() - started


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, help="dataset folder (default: generate the "
                                                  "default synthetic set)")
    parser.add_argument("--model", default="paper")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="v2v-bench-train-"))
    try:
        data = args.data
        if data is None:
            data = work / "syn"
            took = timed(v2v() + ["scenarios", "generate", "--seed", "1", "--out", str(data)])
            print(f"generated the default synthetic set in {took:.0f} s", flush=True)
        train = v2v() + ["train", "--data", str(data), "--model", args.model, "--seed", "1"]
        quiet = timed(train + ["--out", str(work / "quiet")])
        print(f"quiet: {quiet:.0f} s (target <= {QUIET_TARGET_S:.0f} s: "
              f"{'met' if quiet <= QUIET_TARGET_S else 'NOT met'})", flush=True)
        spin = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            busy = timed(train + ["--out", str(work / "busy")])
        finally:
            spin.kill()
            spin.wait()
        ratio = busy / quiet
        print(f"beside a busy process: {busy:.0f} s, {ratio:.2f}x quiet (target <= "
              f"{BUSY_RATIO_TARGET}x: {'met' if ratio <= BUSY_RATIO_TARGET else 'NOT met'})")
        same = all((work / "quiet" / f).read_bytes() == (work / "busy" / f).read_bytes()
                   for f in ("weights.pt",))
        print(f"weights of the two runs: {'identical' if same else 'DIFFERENT'}")
        ok = quiet <= QUIET_TARGET_S and ratio <= BUSY_RATIO_TARGET and same
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
