"""Benchmark: the learned predictors (issue 6).

1. Inference: one batched call of the whole paper framework (NAR for the five parameters,
   10 closed-loop steps, then NARX and RNN) for ``--vehicles`` windows, one torch thread;
   median of ``--calls`` calls. Target: under 5 ms for 100 vehicles. The GRU is timed too.
2. Training (unless ``--no-train``): the paper's networks on the train split of the default
   synthetic set (``v2v scenarios generate --seed 1``, made in a temporary folder unless
   ``--data DIR``), ``--threads`` torch threads. Target: under 3 minutes on two cores.

Usage::

    taskset -c 0,1 python bench/predictor.py [--vehicles 100] [--data DIR] [--no-train]
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")  # one core for numpy's BLAS (set before numpy loads)

import argparse  # noqa: E402
import statistics
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
# Run as a script, bench/ comes first on sys.path and this file would shadow the
# predictor package: drop it and put the repository root first.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from predictor import TrainConfig  # noqa: E402
from predictor.paper import PaperPredictor  # noqa: E402
from predictor.sequence import GRUPredictor  # noqa: E402

INFER_TARGET_S = 0.005
TRAIN_TARGET_S = 180.0


def _median_call(fn, calls: int) -> float:
    fn()
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _windows(data: Path | None):
    from sim.train import split_windows

    if data is not None:
        return split_windows(data)
    from sim.dataset import write_dataset
    from sim.synthetic import default_config, generate_dataset

    folder = Path(tempfile.mkdtemp(prefix="v2v_bench_")) / "syn"
    start = time.perf_counter()
    write_dataset(generate_dataset(default_config(), 1), folder)
    print(f"generated the default synthetic set in {time.perf_counter() - start:.1f} s")
    return split_windows(folder)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=100)
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--data", type=Path, help="dataset folder (default: generate)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads for training")
    parser.add_argument("--no-train", action="store_true", help="time inference only")
    args = parser.parse_args(argv)

    start = time.perf_counter()
    windows, masks = _windows(args.data)
    print(f"{len(windows)} windows ({int(masks['train'].sum())} train) in "
          f"{time.perf_counter() - start:.1f} s")
    train, val = windows.subset(masks["train"]), windows.subset(masks["val"])

    torch.set_num_threads(args.threads)
    if args.no_train:
        cfg = TrainConfig(max_epochs=2, patience=1)
        paper = PaperPredictor(train=cfg).fit(train.subset(slice(0, 2000)), val)
    else:
        start = time.perf_counter()
        paper = PaperPredictor().fit(train, val)
        took = time.perf_counter() - start
        print(f"paper training: {took:.1f} s on {args.threads} thread(s) "
              f"({took / TRAIN_TARGET_S:.2f} x the {TRAIN_TARGET_S:.0f} s target)")
        for name, result in paper.history_.items():
            print(f"  {name:26s} epochs {result.epochs:3d} best {result.best_epoch:3d} "
                  f"val loss {result.val_loss:.3g}")
    gru = GRUPredictor(train=TrainConfig(max_epochs=1, patience=1)).fit(
        train.subset(slice(0, 2000)), val)

    torch.set_num_threads(1)
    batch = windows.subset(masks["test"]).subset(slice(0, args.vehicles))
    for label, model in (("paper framework", paper), ("gru", gru)):
        t = _median_call(lambda: model.predict(batch), args.calls)
        ratio = f" ({t / INFER_TARGET_S:.2f} x the 5 ms target)" if model is paper else ""
        print(f"{label}: {t * 1e3:.2f} ms per batched call of {len(batch)} vehicles, "
              f"1 thread{ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
