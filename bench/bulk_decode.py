"""Benchmark: bulk Part I decoding against bare asn1tools, per frame, in the same run.

* (a) the 4,000 real frames of ``shared/conformance/blind_bsm.hex``;
* (b) 1 M generated frames with Part II: a few thousand distinct valid BSMs (varied
  values, VehicleSafetyExtensions with a path history of 1 to 15 points, a path
  prediction, event flags and lights), encoded with :func:`j2735.encode` and repeated to
  1 M;
* (c) ``v2v bsm decode --file F --out T.parquet`` end to end (a subprocess, wall time) on
  a 1 M-line hex file of the frames of (b).

Bare asn1tools is what ``bench/codec.py`` calls so (``bench.shared.bare_decode``): the
compiled UPER modules without our hardening, ``MessageFrame``, then the
``BasicSafetyMessage`` open type, then each Part II element (its content too, as any
asn1tools user must decode it to read Part I); it is timed on a sample of each set and
its time per frame extrapolated. The bulk decode is
:func:`j2735.batch.decode_part_i_columns` (Part II framing checked, content not), best of
a few runs. Targets: bulk at least 30x faster per frame than bare asn1tools on (a) and
(b); (c) under 10 s. Exits 1 when a target is not met. Usage::

    python -m bench.bulk_decode [--frames 1000000] [--distinct 3000] [--sample 2000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import j2735
from bench.shared import bare_decode, bare_specification, conformance_file
from j2735.batch import decode_part_i_columns

SPEEDUP_TARGET = 30.0
CLI_TARGET_S = 10.0


def generated_frames(count: int, rng: np.random.Generator) -> list[bytes]:
    """``count`` distinct valid frames with Part II, through :func:`j2735.encode`."""
    def u(lo, hi):
        return float(rng.uniform(lo, hi))

    frames = set()
    while len(frames) < count:
        points = tuple(j2735.PathPoint(north_m=u(-300, 0), east_m=u(-300, 300), up_m=u(-5, 5),
                                       age_s=0.1 * (k + 1) + u(0, 0.05))
                       for k in range(int(rng.integers(1, 16))))
        safety = j2735.VehicleSafety(
            events=("eventHardBraking",) if rng.random() < 0.1 else None,
            path_history=j2735.PathHistory(points=points),
            path_prediction=j2735.PathPrediction(radius_m=u(-3000, 3000),
                                                 confidence_pct=float(rng.integers(0, 201)) / 2),
            lights=("lowBeamHeadlightsOn",) if rng.random() < 0.5 else None)
        message = j2735.BasicSafetyMessage(
            msg_cnt=int(rng.integers(0, 128)), temporary_id=rng.bytes(4),
            sec_mark_ms=int(rng.integers(0, 60000)), lat_deg=u(42.0, 42.5),
            lon_deg=u(-84.0, -83.5), elevation_m=u(150, 350),
            accuracy=j2735.PositionalAccuracy(semi_major_m=u(0, 5), semi_minor_m=u(0, 5),
                                              orientation_deg=u(0, 360)),
            transmission="forwardGears", speed_mps=u(0, 40), heading_deg=u(0, 360),
            steering_wheel_angle_deg=u(-90, 90),
            accel=j2735.AccelerationSet(lon_mps2=u(-4, 3), lat_mps2=u(-3, 3),
                                        vert_mps2=u(-1, 1), yaw_rate_dps=u(-20, 20)),
            brakes=j2735.BrakeStatus(wheel_brakes=() if rng.random() < 0.8 else ("leftFront",
                                                                                 "rightFront"),
                                     traction="on", abs="on", scs="off"),
            width_m=u(1.6, 2.6), length_m=u(3.5, 12.0), safety=safety)
        frames.add(j2735.encode(message))
    return sorted(frames)


def bare_per_frame(spec, frames: list[bytes]) -> float:
    """Mean time of bare asn1tools on ``frames`` [s/frame] (one pass after a warm-up)."""
    for data in frames[:50]:
        bare_decode(spec, data)
    start = time.perf_counter()
    for data in frames:
        bare_decode(spec, data)
    return (time.perf_counter() - start) / len(frames)


def bulk_per_frame(frames: list[bytes], repeats: int) -> float:
    """Best time of :func:`decode_part_i_columns` on all ``frames`` [s/frame]."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        decode_part_i_columns(frames)
        best = min(best, time.perf_counter() - start)
    return best / len(frames)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000, help="frames in (b), (c)")
    parser.add_argument("--distinct", type=int, default=3000, help="distinct frames in (b)")
    parser.add_argument("--sample", type=int, default=2000, help="frames bare asn1tools runs")
    args = parser.parse_args(argv)

    blind = [bytes.fromhex(line) for line in conformance_file("blind_bsm.hex").read_text().split()]
    rng = np.random.default_rng(1)
    distinct = generated_frames(args.distinct, rng)
    many = (distinct * -(-args.frames // len(distinct)))[:args.frames]
    lengths = np.array([len(f) for f in distinct])
    print(f"(b): {len(distinct)} distinct generated frames with Part II ({lengths.min()} to "
          f"{lengths.max()} bytes, {np.mean(lengths >= 131):.0%} with a 2-byte length "
          f"determinant), repeated to {len(many):,}")
    spec = bare_specification()

    ok = True
    print(f"{'set':28} {'bare asn1tools':>16} {'bulk':>12} {'speedup':>9}")
    sets = (("(a) blind, 4,000 real", blind, rng.permutation(len(blind)), 5),
            (f"(b) generated, {len(many):,}", many, rng.permutation(len(distinct)), 2))
    for label, frames, order, repeats in sets:
        pool = blind if frames is blind else distinct
        sample = [pool[i] for i in order[:args.sample]]
        t_bare = bare_per_frame(spec, sample)
        expected = decode_part_i_columns(sample, part_ii=True)["message"]
        assert expected == [j2735.decode(f) for f in sample]  # the frames are valid
        t_bulk = bulk_per_frame(frames, repeats)
        speedup = t_bare / t_bulk
        ok &= speedup >= SPEEDUP_TARGET
        print(f"{label:28} {t_bare * 1e6:11.1f} us/f {t_bulk * 1e6:7.3f} us/f {speedup:8.1f}x")
    print(f"  (bare asn1tools timed on {args.sample:,} frames of each set, extrapolated per "
          f"frame; bulk timed on the whole set, best of its runs)")
    print(f"target: bulk >= {SPEEDUP_TARGET:.0f}x bare asn1tools per frame on (a) and (b): "
          f"{'met' if ok else 'NOT met'}")

    with tempfile.TemporaryDirectory(prefix="v2v-bulk-") as tmp:
        src, out = os.path.join(tmp, "frames.hex"), os.path.join(tmp, "t.parquet")
        hexes = [f.hex() for f in distinct]
        with open(src, "w", encoding="ascii") as stream:
            stream.write("\n".join(hexes[i % len(hexes)] for i in range(args.frames)) + "\n")
        size = os.path.getsize(src)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "sim.cli", "bsm", "decode", "--file", src,
                               "--out", out], capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode != 0:
            print(f"error: v2v bsm decode failed ({done.returncode}): {done.stderr.strip()}",
                  file=sys.stderr)
            return 1
        cli_ok = wall < CLI_TARGET_S
        print(f"(c) v2v bsm decode --file F --out T.parquet, {args.frames:,} lines "
              f"({size / 1e6:.0f} MB hex): {wall:.2f} s wall ({os.path.getsize(out) / 1e6:.0f} "
              f"MB parquet); target < {CLI_TARGET_S:.0f} s: {'met' if cli_ok else 'NOT met'}")
    return 0 if ok and cli_ok else 1


if __name__ == "__main__":
    sys.exit(main())
