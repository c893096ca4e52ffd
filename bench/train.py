"""Benchmark: ``v2v train`` as a user types it, on a quiet machine and beside a busy process.

Times the command itself (a subprocess of the installed ``v2v``, wall clock), not a call
inside this process, so the thread plan the command chooses is what is measured:

1. ``v2v train --data DIR --model paper --seed 1 --out M`` on a quiet machine;
2. the same command while one other process keeps a core busy (a Python spin loop);
3. the weights of both runs compared byte for byte (the thread plan must not change them);
4. with ``--baseline REV``: steps 1 and 2 with the code of git revision REV (a temporary
   worktree, its packages first on the path), the busy run cut at ``--cap`` seconds, so
   the times read as ratios measured in one run.

DIR is the default synthetic set (``v2v scenarios generate --seed 1``, made in a temporary
folder unless ``--data DIR``). Targets: (1) at most 3 minutes on 2 cores; (2) no slower
than 1.5x (1). Exits 1 when a target is missed. Usage::

    python -m bench.train [--data DIR] [--model paper] [--baseline REV [--cap 300]]
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench.shared import revision_tree, v2v_command

QUIET_TARGET_S = 180.0
BUSY_RATIO_TARGET = 1.5


def v2v() -> list[str]:
    """The command line of the installed ``v2v`` (the console script beside this
    interpreter)."""
    script = Path(sys.executable).with_name("v2v")
    if not script.is_file():
        raise SystemExit(f"{script} not found: install the project (pip install -e .)")
    return [str(script)]


def timed(command: list[str], cwd: Path | None = None, cap: float | None = None) -> float:
    """Wall seconds of ``command`` (its output discarded; a failure stops the bench); inf
    when it runs past ``cap`` seconds (it is stopped)."""
    started = time.perf_counter()
    try:
        done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, cwd=cwd, timeout=cap)
    except subprocess.TimeoutExpired:
        return float("inf")
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n"
                         f"{done.stderr[-2000:]}")
    return time.perf_counter() - started


@contextlib.contextmanager
def busy_core() -> Iterator[None]:
    """One other process keeping a core busy (a Python spin loop) for the body."""
    spin = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield
    finally:
        spin.kill()
        spin.wait()


def _baseline(args, data: Path, work: Path, quiet: float, busy: float) -> None:
    """Time the same command with the code of revision ``args.baseline``, quiet and beside
    a busy process, and print both against this code's times."""
    def command(out: str) -> list[str]:
        return v2v_command("train", "--data", str(data), "--model", args.model, "--seed",
                           "1", "--out", str(work / out))

    with revision_tree(args.baseline, work / "baseline-code") as tree:
        then_quiet = timed(command("b-quiet"), cwd=tree)
        with busy_core():
            then_busy = timed(command("b-busy"), cwd=tree, cap=args.cap)

    def shown(now: float, then: float) -> str:
        if then == float("inf"):
            return f"over {args.cap:.0f} s (this code under {now / args.cap:.2f}x of it)"
        return f"{then:.0f} s (this code {now / then:.2f}x of it)"

    print(f"baseline ({args.baseline}): quiet {shown(quiet, then_quiet)}, beside a busy "
          f"process {shown(busy, then_busy)}")
    if (work / "b-quiet" / "weights.pt").is_file():
        same = ((work / "b-quiet" / "weights.pt").read_bytes()
                == (work / "quiet" / "weights.pt").read_bytes())
        print(f"weights against the baseline's: {'identical' if same else 'DIFFERENT'}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, help="dataset folder (default: generate the "
                                                  "default synthetic set)")
    parser.add_argument("--model", default="paper")
    parser.add_argument("--baseline", metavar="REV", help="also time the code of this git "
                                                         "revision")
    parser.add_argument("--cap", type=float, default=300.0,
                        help="seconds after which the baseline's busy run is stopped")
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
        with busy_core():
            busy = timed(train + ["--out", str(work / "busy")])
        ratio = busy / quiet
        print(f"beside a busy process: {busy:.0f} s, {ratio:.2f}x quiet (target <= "
              f"{BUSY_RATIO_TARGET}x: {'met' if ratio <= BUSY_RATIO_TARGET else 'NOT met'})")
        same = ((work / "quiet" / "weights.pt").read_bytes()
                == (work / "busy" / "weights.pt").read_bytes())
        print(f"weights of the two runs: {'identical' if same else 'DIFFERENT'}")
        ok = quiet <= QUIET_TARGET_S and ratio <= BUSY_RATIO_TARGET and same
        if args.baseline:
            _baseline(args, data, work, quiet, busy)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
