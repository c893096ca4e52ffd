"""The ``v2v`` command line.

Every subcommand reports a bad record as one JSON line and goes on, then exits non-zero;
other failures print one ``error: ...`` line (a full traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, Callable

import j2735

log = logging.getLogger("v2vsim")

EXIT_OK, EXIT_RECORD_FAILED, EXIT_USAGE = 0, 1, 2


class CLIError(Exception):
    """A usage problem the user can fix (bad path, missing input)."""


def _user_errors() -> tuple[type[Exception], ...]:
    """The error types whose message is for the user: one ``error:`` line, no traceback."""
    from sim.dataset import DatasetError
    from sim.synthetic import SyntheticConfigError

    from channel import ChannelError
    from predictor import PredictorError
    from sim.broadcast import BroadcastError
    from sim.sweep import SweepConfigError, SweepError

    return (CLIError, j2735.J2735Error, DatasetError, SyntheticConfigError, ChannelError,
            PredictorError, BroadcastError, SweepConfigError, SweepError)


def _sensor(args):
    """The ``--sensor`` spec as a :class:`sim.sensors.SensorNoise` (None: no model)."""
    from sim.sensors import SensorError, parse_sensor

    try:
        return parse_sensor(args.sensor)
    except SensorError as exc:
        raise CLIError(f"--sensor: {exc}") from None


SENSOR_HELP = ("the senders' measurement errors: none (the data as they are; default), "
               "perfect, typical (1 m GNSS with 30 s correlation, 0.05 m/s, 0.2 deg/s) or "
               "gnss=SIGMA_M,tau=S,speed=SIGMA_MPS,yaw=SIGMA_DPS; seeded by --seed")


# --------------------------------------------------------------------------------------
# Input and output
# --------------------------------------------------------------------------------------

def _records(args) -> Iterator[tuple[int, str]]:
    """(line number, text) of every non-blank input record, from arguments or --file."""
    if args.file is not None and args.items:
        raise CLIError("give records as arguments or with --file, not both")
    if args.file is None:
        if not args.items:
            raise CLIError("no input: give records as arguments, or --file PATH (- for stdin)")
        yield from enumerate(args.items, start=1)
        return
    stream = _open_input(args.file)
    try:
        for number, line in enumerate(stream, start=1):
            text = line.strip()
            if text and not text.startswith("#"):
                yield number, text
    finally:
        if stream is not sys.stdin:
            stream.close()


def _open_input(path: str) -> IO[str]:
    if path == "-":
        return sys.stdin
    try:
        return open(path, encoding="utf-8")
    except OSError as exc:
        raise CLIError(f"cannot read --file {path}: {exc.strerror}") from None


def _parse_hex(text: str) -> bytes:
    compact = "".join(text.split())
    if compact[:2].lower() == "0x":
        compact = compact[2:]
    try:
        return bytes.fromhex(compact)
    except ValueError:
        raise j2735.J2735DecodeError(
            f"not a hex string: {text[:40]!r}{'...' if len(text) > 40 else ''}") from None


def _parse_json(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise j2735.J2735EncodeError(f"not JSON: {exc.msg} at column {exc.colno}") from None


def _run_records(records: Iterable[tuple[int, str]], convert: Callable[[str], str],
                 out: IO[str]) -> int:
    """Convert each record, writing one output line each; failures become error lines."""
    done = failed = 0
    for number, text in records:
        try:
            line = convert(text)
        except j2735.J2735Error as exc:
            failed += 1
            log.debug("record %d failed", number, exc_info=True)
            line = json.dumps({"line": number, "error": str(exc)})
        else:
            done += 1
        out.write(line + "\n")
    log.info("%d record(s) converted, %d failed", done, failed)
    return EXIT_RECORD_FAILED if failed else EXIT_OK


# --------------------------------------------------------------------------------------
# v2v bsm decode / encode
# --------------------------------------------------------------------------------------

def _decoder(fmt: str) -> Callable[[str], str]:
    def convert(text: str) -> str:
        frame = j2735.decode_raw(_parse_hex(text))
        if fmt == "raw":
            return json.dumps(j2735.raw_to_jsonable(frame))
        if fmt == "xer":
            return j2735.raw_to_xer(frame)
        return json.dumps(j2735.bsm_to_jsonable(j2735.from_raw(frame)))
    return convert


def _encoder(fmt: str) -> Callable[[str], str]:
    def convert(text: str) -> str:
        value = _parse_json(text)
        if fmt == "raw":
            return j2735.encode_raw(j2735.raw_from_jsonable(value)).hex()
        return j2735.encode(j2735.bsm_from_jsonable(value)).hex()
    return convert


def cmd_bsm_decode(args) -> int:
    return _run_records(_records(args), _decoder(args.format), sys.stdout)


def cmd_bsm_encode(args) -> int:
    return _run_records(_records(args), _encoder(args.format), sys.stdout)


def cmd_demo(args) -> int:
    """Encode a sample BSM from SI values, then decode it at both levels."""
    from sim.demo import sample_bsm

    bsm = sample_bsm()
    data = j2735.encode(bsm)
    print(f"A BSM in SI units, encoded as a {len(data)}-byte UPER MessageFrame:")
    print(f"  {data.hex()}")
    print("Decoded, raw J2735 level (v2v bsm decode --format raw):")
    print("  " + json.dumps(j2735.raw_to_jsonable(j2735.decode_raw(data))))
    print("Decoded, physical units (v2v bsm decode --format si):")
    print("  " + json.dumps(j2735.bsm_to_jsonable(j2735.decode(data))))
    return EXIT_OK


# --------------------------------------------------------------------------------------
# v2v scenarios generate / import / events / plot
# --------------------------------------------------------------------------------------

def _write(ds, out: str) -> None:
    from sim.dataset import write_dataset

    folder = write_dataset(ds, out)
    kinds: dict[str, int] = {}
    for kind in ds.scenarios.column("kind").to_pylist():
        kinds[kind] = kinds.get(kind, 0) + 1
    summary = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()))
    print(f"wrote {ds.scenarios.num_rows} scenario(s) ({summary}), "
          f"{ds.trajectories.num_rows} rows to {folder}")


def cmd_scenarios_generate(args) -> int:
    from sim.synthetic import default_config, generate_dataset

    config = default_config() if args.n is None else default_config(args.n)
    _write(generate_dataset(config, args.seed), args.out)
    return EXIT_OK


def cmd_scenarios_import(args) -> int:
    from sim import loaders

    if not os.path.exists(args.path):
        raise CLIError(f"cannot read {args.path}: no such file")
    if args.source == "ngsim" and loaders.ngsim_format(args.path) == "original":
        # The original NGSIM CSV format: one site per file, named by --location.
        ds = loaders.load_ngsim_original(args.path, args.location)
    else:
        load = {"ngsim": loaders.load_ngsim, "bsmp1": loaders.load_bsmp1,
                "nyc": loaders.load_nyc}[args.source]
        ds = load(args.path)
    _write(ds, args.out)
    return EXIT_OK



def _read(folder: str):
    from sim.dataset import read_dataset

    return read_dataset(folder)


def cmd_scenarios_events(args) -> int:
    import pyarrow.parquet as pq

    from sim.events import find_lane_changes

    events = find_lane_changes(_read(args.dir))
    path = os.path.join(args.dir, "events.parquet")
    pq.write_table(events, path)
    cut_ins = sum(events.column("cut_in").to_pylist())
    print(f"wrote {events.num_rows} lane change(s), {cut_ins} cut-in(s), to {path}")
    return EXIT_OK


def cmd_scenarios_plot(args) -> int:
    from sim.events import find_lane_changes
    from sim.plots import lane_change_profiles, plot_profiles, plot_scenario

    ds = _read(args.dir)
    os.makedirs(args.out, exist_ok=True)
    scenario = args.scenario or ds.scenario_ids[0]
    if scenario not in ds.scenario_ids:
        raise CLIError(f"--scenario {scenario!r} is not in {args.dir}")
    written = [plot_scenario(ds, scenario, os.path.join(args.out, f"{scenario}.png"))]
    if args.compare:
        other = _read(args.compare)
        named = {os.path.basename(os.path.normpath(folder)) or folder:
                 lane_change_profiles(data, find_lane_changes(data))
                 for folder, data in ((args.dir, ds), (args.compare, other))}
        written.append(plot_profiles(named, os.path.join(args.out, "lane_change_profiles.png")))
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# v2v channel simulate
# --------------------------------------------------------------------------------------

def _progress(env, seconds: float, stream):
    """A SimPy process drawing a progress bar with the simulated time done and an ETA."""
    started = time.perf_counter()
    step = max(seconds / 50, 0.1)
    while env.now < seconds:
        yield env.timeout(min(step, seconds - env.now))
        done = env.now / seconds
        elapsed = time.perf_counter() - started
        eta = elapsed * (1 - done) / done if done else float("nan")
        bar = "#" * int(30 * done)
        stream.write(f"\r[{bar:<30}] {done:4.0%} {env.now:.0f}/{seconds:g} s simulated, "
                     f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s")
        stream.flush()
    stream.write("\n")


def cmd_channel_simulate(args) -> int:
    if args.data:
        return _simulate_dataset(args)
    import simpy

    from channel import parse_drop, simulate
    from sim.geodesy import LocalFrame
    from sim.traffic import Platoons

    drop = parse_drop(args.drop)
    try:
        traffic = Platoons(args.vehicles)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    if not args.seconds > 0:
        raise CLIError(f"--seconds must be > 0, got {args.seconds}")
    log.info("simulating %d vehicles for %g s, drop %s, seed %d", args.vehicles,
             args.seconds, drop.spec, args.seed)
    env = simpy.Environment()
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    if show:
        env.process(_progress(env, args.seconds, sys.stderr))
    result = simulate(args.vehicles, args.seconds, drop, args.seed, env=env,
                      frames=traffic.frames(LocalFrame()), positions=traffic.positions)
    _write_run(result, args.out, args)
    return EXIT_OK


def _write_run(result, out: str, args) -> None:
    from channel import write_pcap

    result.write(out)
    print(f"wrote {len(result.tx_time_s)} transmissions and their receptions to {out}")
    if args.pcap:
        pcap = args.pcap if not args.data else os.path.join(out, os.path.basename(args.pcap))
        count = write_pcap(pcap, ((float(t), int(s), result.frame(i)) for i, (t, s) in
                                  enumerate(zip(result.tx_time_s, result.tx_sender))))
        print(f"wrote {count} frames to {pcap}")
    if args.pcap_received:
        folder = (args.pcap_received if not args.data else
                  os.path.join(out, os.path.basename(os.path.normpath(args.pcap_received))))
        _write_received_pcaps(result, folder)


def _simulate_dataset(args) -> int:
    """Each scenario of a dataset (or those named) over the channel, one run folder each:
    OUT/SCENARIO_ID/. A scenario that cannot be put on the air is reported as one JSON line
    and skipped; the exit status is then 1."""
    from channel import parse_drop
    from sim.broadcast import Skipped, attempt, iter_frames, on_air

    drop = parse_drop(args.drop)
    sensor = _sensor(args)
    ds = _read(args.data)
    scenarios = ds.scenario_ids
    wanted = args.scenario or scenarios
    known = set(scenarios)
    unknown = [s for s in wanted if s not in known]
    if unknown:
        raise CLIError(f"--scenario {unknown[0]!r} is not in {args.data} (it has "
                       f"{len(scenarios)} scenarios, e.g. {next(iter(scenarios), '-')!r})")
    failed = Skipped.printed()
    for sf in iter_frames(ds, scenario_ids=wanted, errors=failed, sensor=sensor,
                          sensor_seed=args.seed):
        result = attempt(failed, sf.scenario_id, on_air, sf, drop, args.seed)
        if result is not None:
            _write_run(result, os.path.join(args.out, sf.scenario_id), args)
    return EXIT_RECORD_FAILED if failed else EXIT_OK


def _write_received_pcaps(result, folder: str) -> None:
    """One pcap per receiver of what it received, stamped with the reception times."""
    from channel import write_pcap

    os.makedirs(folder, exist_ok=True)
    rx = result.receptions_table()
    receivers = rx.column("receiver").to_numpy()
    tx_index = rx.column("tx_index").to_numpy()
    sender = rx.column("sender").to_numpy()
    rx_time = rx.column("rx_time_s").to_numpy()
    for receiver in sorted(set(receivers.tolist())):
        rows = receivers == receiver
        path = os.path.join(folder, f"received-{receiver}.pcap")
        write_pcap(path, ((float(t), int(s), result.frame(int(i))) for t, s, i in
                          zip(rx_time[rows], sender[rows], tx_index[rows])))
    print(f"wrote what each of {len(set(receivers.tolist()))} receivers received to {folder}")


def cmd_channel_trace(args) -> int:
    from sim.traces import lost_counts, reception_sequences, write_trace

    try:
        sequences = reception_sequences(_read(args.dir))
    except ValueError as exc:
        if isinstance(exc, _user_errors()):
            raise
        raise CLIError(str(exc)) from None
    if not sequences:
        raise CLIError(f"{args.dir}: no scenario with a host and msgCnt values to trace")
    write_trace(sequences, args.out)
    lost = sum(lost_counts(sequences).values())
    frames = sum(len(s) for s in sequences.values())
    print(f"wrote {len(sequences)} link(s), {lost} of {frames} messages lost, to {args.out}")
    return EXIT_OK


def cmd_channel_plot(args) -> int:
    from sim.plots import plot_channel

    if not os.path.isfile(os.path.join(args.dir, "receptions.parquet")):
        raise CLIError(f"{args.dir}: not a channel run (no receptions.parquet)")
    out = args.out or os.path.join(args.dir, "channel.png")
    print(f"wrote {plot_channel(args.dir, out)}")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# v2v reconstruct
# --------------------------------------------------------------------------------------

def cmd_reconstruct(args) -> int:
    import pyarrow.parquet as pq

    from channel import parse_drop
    from predictor.estimators import parse_estimator
    from sim import reconstruct
    from sim.broadcast import Skipped, scenario_frames

    drop = parse_drop(args.drop)
    estimators = [e.strip() for e in args.estimators.split(",") if e.strip()]
    if not estimators:
        raise CLIError("--estimators must name at least one estimator (zoh, linear, kalman)")
    for spec in estimators:
        parse_estimator(spec)
    sensor = _sensor(args)
    ds = _read(args.data)
    failed = Skipped.printed()  # each scenario that cannot be sent: one JSON line, skipped
    frames = scenario_frames(ds, errors=failed, sensor=sensor, sensor_seed=args.seed)
    result = frames and reconstruct.run(frames, drop, args.seed, estimators, errors=failed)
    if not result or not result.frames:
        raise CLIError(f"{args.data}: no scenario could be put on the air")
    frames = result.frames
    os.makedirs(args.out, exist_ok=True)
    table = result.errors.replace_schema_metadata({"v2vsim.reconstruct": json.dumps({
        "data": os.path.abspath(args.data), "drop": result.drop, "seed": args.seed,
        "sensor": args.sensor,
        "estimators": estimators, "scenarios": len(frames), "skipped": len(failed)})})
    pq.write_table(table, os.path.join(args.out, "errors.parquet"))
    figure = reconstruct.plot_example(result, os.path.join(args.out, "reconstruction.png"))
    for row in table.to_pylist():
        print(f"{row['estimator']:>10} {row['signal']:<20} rmse {row['rmse']:.4g} "
              f"p90 {row['p90_abs']:.4g} n {row['n']}")
    print(f"wrote {os.path.join(args.out, 'errors.parquet')} and {figure}")
    return EXIT_RECORD_FAILED if failed else EXIT_OK


# --------------------------------------------------------------------------------------
# v2v train
# --------------------------------------------------------------------------------------

def cmd_train(args) -> int:
    from predictor.errors import PredictorError
    from sim.train import train

    try:
        info = train(args.data, args.out, model=args.model, seed=args.seed,
                     split_seed=args.split_seed, stride_steps=args.stride,
                     histories=args.histories, drop_aware=args.drop_aware,
                     sensor=_sensor(args),
                     sources=[s for arg in args.source or () for s in arg.split(",") if s],
                     **({"mirror": True} if args.mirror else {}))
    except PredictorError as exc:
        raise CLIError(str(exc)) from None
    w = info["windows"]
    print(f"trained {info['model']} on {w['train']} window(s), early-stopped on {w['val']} "
          f"({w['test']} left for test) in {info['fit_s']:.1f} s")
    print(f"wrote {info['out']}")
    return EXIT_OK


def _add_train(commands, common) -> None:
    tr = commands.add_parser(
        "train", parents=[common], help="train a learned predictor on a dataset",
        description="Fit a learned predictor on the train split (70%% of the scenarios) of "
                    "DIR's prediction windows, early-stopping on the validation split; write "
                    "the model folder MODEL (weights.pt, model.json with the data id and "
                    "split seed, so 'v2v evaluate' on DIR scores only the test split).")
    tr.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    tr.add_argument("--out", required=True, metavar="MODEL", help="model folder to write")
    from sim.train import MODEL_NAMES

    tr.add_argument("--model", choices=MODEL_NAMES, default="paper",
                    help="paper: the paper's NAR/NARX/RNN (default); paper-residual: the same "
                         "with the lateral dead-reckoning residual as the RNN's fourth input; "
                         "gru: a GRU sequence model")
    tr.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    tr.add_argument("--split-seed", type=int, default=0,
                    help="seed of the scenario split (default 0)")
    tr.add_argument("--stride", type=int, default=10, metavar="STEPS",
                    help="steps between a target's training windows (default 10, one a "
                         "second; 1 or 2 for small data such as NGSIM)")
    tr.add_argument("--histories", choices=("truth", "received"), default="truth",
                    help="training histories: the dataset's values (truth, default; what "
                         "'v2v evaluate' scores on) or as the host decodes the BSMs over an "
                         "ideal channel (received: J2735 resolutions, --sensor errors; what "
                         "the sweep trains on)")
    tr.add_argument("--drop-aware", action="store_true",
                    help="also train on the histories the host rebuilds over a lossy channel "
                         "(each scenario through bytes, channel and an estimator, with a drop "
                         "model, rate and estimator drawn per scenario)")
    tr.add_argument("--sensor", default="none",
                    help="with --histories received or --drop-aware: " + SENSOR_HELP)
    tr.add_argument("--mirror", action="store_true",
                    help="gru: also train on left/right mirrored copies of the windows "
                         "(helps small data such as NGSIM; twice the training time)")
    tr.add_argument("--source", action="append", metavar="SRC",
                    help="train only on scenarios whose source is SRC (e.g. ngsim:US-101); "
                         "repeat or comma-separate for several")
    tr.set_defaults(func=cmd_train)


# --------------------------------------------------------------------------------------
# v2v evaluate
# --------------------------------------------------------------------------------------

def cmd_evaluate(args) -> int:
    from predictor.errors import PredictorError
    from sim.evaluate import evaluate

    try:
        info = evaluate(args.data, args.out, model=args.model, windows=args.windows,
                        seed=args.seed, n_boot=args.n_boot)
    except PredictorError as exc:
        raise CLIError(str(exc)) from None
    print(f"evaluated {', '.join(info['models'])} on {info['n_windows']} window(s) of "
          f"{info['n_scenarios']} scenario(s) ({info['windows']}, split {info['split']})")
    for path in info["files"]:
        print(f"wrote {path}")
    return EXIT_OK


def _add_evaluate(commands, common) -> None:
    ev = commands.add_parser(
        "evaluate", parents=[common], help="score the kinematic baselines (and a trained "
                                           "model) on a dataset's prediction windows",
        description="Predict 1 s ahead on every window of DIR with the baselines kinematic, "
                    "cv, ca, ctrv and ctra (and --model); write OUT/metrics.parquet "
                    "(per-step P90 and RMSE of the longitudinal and lateral error with "
                    "bootstrap 95%% intervals), OUT/summary.parquet (ADE, FDE) and figures. "
                    "When DIR is the data the model was trained on, only its test split.")
    ev.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    ev.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    ev.add_argument("--model", metavar="MODEL", help="a saved model folder (default: the "
                                                     "baselines only)")
    ev.add_argument("--windows", choices=("all", "lane_change"), default="all",
                    help="all windows (default) or those around the lane changes of "
                         "'v2v scenarios events'")
    ev.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    ev.add_argument("--n-boot", type=int, default=200, help="bootstrap replicates (200)")
    ev.set_defaults(func=cmd_evaluate)


# --------------------------------------------------------------------------------------
# v2v sweep
# --------------------------------------------------------------------------------------

def cmd_sweep(args) -> int:
    from sim.sweep import load_config, run_sweep

    config = load_config(args.config, quick=args.quick)
    out = args.out or ("sweep-quick" if args.quick else "sweep")
    summary = run_sweep(config, out, workers=args.workers, dask_scheduler=args.dask_scheduler,
                        quiet=args.quiet)
    print(f"wrote {summary['results']} ({summary['units']} units, {summary['ran']} run now, "
          f"{summary['total_s']:.0f} s) and {summary.get('report', '')}")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# Parser
# --------------------------------------------------------------------------------------

def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                        help="log more (-v info, -vv debug) on stderr")
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show full tracebacks")
    return common


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = argparse.ArgumentParser(
        prog="v2v", parents=[common],
        description="v2vsim: J2735 BSMs over a lossy V2V channel.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    bsm = commands.add_parser("bsm", parents=[common], help="decode and encode J2735 BSMs",
                              description="Decode and encode J2735 BSM MessageFrames (UPER).")
    bsm_commands = bsm.add_subparsers(dest="bsm_command", metavar="COMMAND", required=True)

    decode = bsm_commands.add_parser(
        "decode", parents=[common], help="UPER hex -> JSON (or XER), one line per frame",
        description="Decode UPER MessageFrames given as hex, one JSON object per frame per "
                    "line in input order. A frame that fails prints {\"line\": N, \"error\": "
                    "...} and the command goes on; the exit status is 1 if any failed.")
    decode.add_argument("items", nargs="*", metavar="HEX", help="frames as hex")
    decode.add_argument("--file", metavar="PATH", help="read hex frames, one a line (- stdin)")
    decode.add_argument("--format", choices=("si", "raw", "xer"), default="si",
                        help="si: physical units (default); raw: J2735 integers and "
                             "standard field names; xer: XML of the raw level")
    decode.set_defaults(func=cmd_bsm_decode)

    encode = bsm_commands.add_parser(
        "encode", parents=[common], help="JSON -> UPER hex, one line per record",
        description="Encode JSON records (as 'decode' prints them), one a line, into UPER "
                    "hex. A record that fails prints {\"line\": N, \"error\": ...} and the "
                    "command goes on; the exit status is 1 if any failed.")
    encode.add_argument("items", nargs="*", metavar="JSON", help="records as JSON")
    encode.add_argument("--file", metavar="PATH", help="read JSON records, one a line (- stdin)")
    encode.add_argument("--format", choices=("si", "raw"), default="si",
                        help="the form of the records (default si)")
    encode.set_defaults(func=cmd_bsm_encode)

    scen = commands.add_parser("scenarios", parents=[common],
                               help="generate, import, inspect and plot trajectory datasets",
                               description="Trajectory datasets (a folder: trajectories.parquet, "
                                           "scenarios.parquet, meta.json).")
    scen_commands = scen.add_subparsers(dest="scenarios_command", metavar="COMMAND",
                                        required=True)
    gen = scen_commands.add_parser("generate", parents=[common],
                                   help="seeded synthetic highway scenarios (cut-ins and "
                                        "distractors)")
    gen.add_argument("--n", type=int, help="number of scenarios (default: the default set, "
                                           "enough cut-ins for >= 90 test cut-ins)")
    gen.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    gen.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    gen.set_defaults(func=cmd_scenarios_generate)
    imp = scen_commands.add_parser("import", parents=[common],
                                   help="real recordings into the data model")
    imp.add_argument("source", choices=("ngsim", "bsmp1", "nyc"),
                     help="ngsim: the CommonRoad NGSIM table; bsmp1: SPMD BsmP1 CSV; "
                          "nyc: NYC CV pilot event JSON")
    imp.add_argument("path", help="the file to read")
    imp.add_argument("--location", default="US-101",
                     help="NGSIM site of a file in the original NGSIM CSV format "
                          "(US-101, Lankershim, Peachtree; default US-101); the CommonRoad "
                          "table names its own")
    imp.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    imp.set_defaults(func=cmd_scenarios_import)
    ev = scen_commands.add_parser("events", parents=[common],
                                  help="find lane changes and cut-ins: DIR/events.parquet")
    ev.add_argument("dir", metavar="DIR", help="dataset folder")
    ev.set_defaults(func=cmd_scenarios_events)
    plot = scen_commands.add_parser("plot", parents=[common],
                                    help="top-down view and lateral offset of a scenario")
    plot.add_argument("dir", metavar="DIR", help="dataset folder")
    plot.add_argument("--scenario", help="scenario id (default: the first)")
    plot.add_argument("--compare", metavar="DIR2",
                      help="also plot lane-change lateral profiles of DIR against DIR2")
    plot.add_argument("--out", default=".", metavar="FOLDER", help="where to write PNGs")
    plot.set_defaults(func=cmd_scenarios_plot)

    chan = commands.add_parser("channel", parents=[common], help="the simulated DSRC channel",
                               description="BSM broadcast over a lossy DSRC channel (SimPy).")
    chan_commands = chan.add_subparsers(dest="channel_command", metavar="COMMAND",
                                        required=True)
    simul = chan_commands.add_parser(
        "simulate", parents=[common], help="broadcast BSMs between N vehicles and log receptions",
        description="N vehicles in platoons on a straight three-lane road broadcast BSMs every "
                    "100 ms; writes DIR/transmissions.parquet, DIR/receptions.parquet and "
                    "DIR/summary.json.")
    simul.add_argument("--data", metavar="DIR",
                       help="broadcast the vehicles of this dataset's scenarios instead "
                            "(each scenario to OUT/SCENARIO_ID; --vehicles and --seconds "
                            "do not apply)")
    simul.add_argument("--scenario", action="append", metavar="ID",
                       help="with --data: only this scenario (repeatable)")
    simul.add_argument("--vehicles", type=int, default=10, help="number of vehicles (10)")
    simul.add_argument("--seconds", type=float, default=10.0, help="simulated time [s] (10)")
    simul.add_argument("--drop", default="none",
                       help="drop model: none, bernoulli:p=P, gilbert-elliott:loss=L,burst=B, "
                            "distance[:k=v,...], trace:FILE, or A+B (default none)")
    simul.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    simul.add_argument("--sensor", default="none", help="with --data: " + SENSOR_HELP)
    simul.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    simul.add_argument("--pcap", metavar="FILE", help="also write what was sent as pcap")
    simul.add_argument("--pcap-received", metavar="FOLDER",
                       help="also write, per receiver, what it received (received-ID.pcap)")
    simul.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="show a progress bar on stderr (default: when it is a terminal)")
    simul.set_defaults(func=cmd_channel_simulate)
    ctrace = chan_commands.add_parser(
        "trace", parents=[common], help="per-link reception sequences of a real log, as a "
                                        "trace file for --drop trace:FILE",
        description="Reconstruct which BSMs each host missed from the msgCnt gaps of a "
                    "dataset (e.g. 'v2v scenarios import nyc ...') and write a trace file.")
    ctrace.add_argument("dir", metavar="DIR", help="a dataset folder with msg_cnt")
    ctrace.add_argument("--out", required=True, metavar="FILE", help="trace CSV to write")
    ctrace.set_defaults(func=cmd_channel_trace)
    cplot = chan_commands.add_parser("plot", parents=[common],
                                     help="IRT distribution and reception timeline of a run")
    cplot.add_argument("dir", metavar="DIR", help="a folder written by 'channel simulate'")
    cplot.add_argument("--out", metavar="PNG", help="image to write (default DIR/channel.png)")
    cplot.set_defaults(func=cmd_channel_plot)

    recon = commands.add_parser(
        "reconstruct", parents=[common], help="rebuild lost BSMs with each estimator and score",
        description="Broadcast every scenario of DIR through the channel with --drop, rebuild "
                    "each remote vehicle's series at the host with each estimator (online, "
                    "causal) and write OUT/errors.parquet (estimator, signal, rmse, p90_abs, "
                    "n; SI units, position error in metres) and OUT/reconstruction.png.")
    recon.add_argument("--data", required=True, metavar="DIR", help="a dataset folder")
    recon.add_argument("--drop", default="bernoulli:p=0.4",
                       help="drop model spec, as for 'v2v channel simulate' (bernoulli:p=0.4)")
    recon.add_argument("--estimators", default="zoh,linear,kalman",
                       help="comma-separated estimator specs (zoh,linear,kalman; parameters "
                            "as kalman:q_accel=...)")
    recon.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    recon.add_argument("--sensor", default="none", help=SENSOR_HELP + "; the errors are "
                       "measured against the true motion")
    recon.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    recon.set_defaults(func=cmd_reconstruct)

    _add_train(commands, common)
    _add_evaluate(commands, common)

    sweep = commands.add_parser(
        "sweep", parents=[common], help="the packet-drop sweep through the whole stack "
                                        "(the main job)",
        description="Run the packet-drop sweep: scenarios -> BSM bytes -> SimPy channel at each "
                    "drop rate and model -> decode -> each estimator -> each predictor -> "
                    "P90/RMSE per step. With no arguments, the default sweep. Resumable: run "
                    "the same command again to finish an interrupted sweep.")
    sweep.add_argument("--config", metavar="FILE.toml", help="settings to change (see "
                                                             "examples/sweep.toml)")
    sweep.add_argument("--out", metavar="DIR", help="results folder (sweep, or sweep-quick)")
    sweep.add_argument("--workers", type=int, help="local worker processes (all cores)")
    sweep.add_argument("--dask-scheduler", metavar="ADDRESS",
                       help="run the cells on this Dask cluster instead")
    sweep.add_argument("--quick", action="store_true",
                       help="a small version of the same grid (about a minute)")
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=cmd_sweep)

    demo = commands.add_parser("demo", parents=[common],
                               help="show a BSM encoded and decoded (the codec in one look)")
    demo.set_defaults(func=cmd_demo)
    return parser


def _configure_logging(verbosity: int) -> None:
    """Send v2vsim's log to stderr at the level -v asks for (warnings only by default)."""
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 \
        else logging.DEBUG
    for handler in [h for h in log.handlers if getattr(h, "v2v_cli", False)]:
        log.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.v2v_cli = True
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    log.addHandler(handler)
    log.setLevel(level)
    log.propagate = False


def main(argv: list[str] | None = None) -> int:
    """Run ``v2v`` with `argv` (default: the process arguments); returns the exit status."""
    args = build_parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    _configure_logging(getattr(args, "verbose", 0) + (2 if debug else 0))
    try:
        return args.func(args)
    except _user_errors() as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # The reader went away (v2v ... | head): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place a user sees an unexpected bug
        if debug:
            raise
        print(f"error: internal error ({type(exc).__name__}: {exc}); rerun with --debug "
              f"for the traceback", file=sys.stderr)
        return 70


if __name__ == "__main__":
    sys.exit(main())
