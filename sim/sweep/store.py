"""A sweep's results folder: one file per finished unit, written atomically, so that a run
killed at any moment resumes with only the missing units.

Layout of ``OUT``:

* ``meta.json``: the configuration (and its id), package versions, seeds, the data and
  model ids, the git commit; a folder holds one configuration only;
* ``cells/UNIT.parquet``: each unit's rows, written to a temporary name, flushed to disk
  and renamed into place (a reader sees the whole file or none);
* ``results.parquet``: every unit's rows, sorted, made from ``cells/`` at the end (also
  atomically), so it is the same bytes however often the run was interrupted.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from .cells import RESULTS_SCHEMA, Unit, _SORT
from .config import SweepConfig, SweepConfigError

__all__ = ["Store", "atomic_write_bytes"]

META = "meta.json"
CELLS = "cells"
RESULTS = "results.parquet"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that it appears whole or not at all."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _table_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


class Store:
    """The results folder ``out`` of ``config`` (created; refused if it holds another
    configuration's results or anything else)."""

    def __init__(self, out: str | Path, config: SweepConfig) -> None:
        self.out = Path(out)
        self.config = config
        meta = self.out / META
        if meta.is_file():
            try:
                held = json.loads(meta.read_text(encoding="utf-8")).get("config_id")
            except (OSError, json.JSONDecodeError):
                held = None
            if held != config.config_id:
                raise SweepConfigError(
                    f"{self.out} holds the results of another configuration (id {held}, this "
                    f"one is {config.config_id}); use another --out or empty it")
        elif self.out.exists() and any(p.name != CELLS for p in self.out.iterdir()):
            raise SweepConfigError(f"{self.out} is not empty and is not a sweep's folder; use "
                                   f"another --out")
        (self.out / CELLS).mkdir(parents=True, exist_ok=True)
        for stale in (self.out / CELLS).glob(".*.tmp*"):  # a killed writer's leftovers
            stale.unlink(missing_ok=True)

    def write_meta(self, extra: dict[str, Any]) -> None:
        doc = {"config_id": self.config.config_id, "config": self.config.to_dict(),
               "versions": _versions(), "git_commit": _git_commit(), **extra}
        atomic_write_bytes(self.out / META,
                           (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())

    def path(self, unit: Unit) -> Path:
        return self.out / CELLS / f"{unit.key}.parquet"

    def done(self, unit: Unit) -> bool:
        return self.path(unit).is_file()

    def save(self, unit: Unit, table: pa.Table) -> None:
        atomic_write_bytes(self.path(unit), _table_bytes(table.cast(RESULTS_SCHEMA)))

    def assemble(self, units: list[Unit]) -> Path:
        """``results.parquet`` from every unit's file (all must be there)."""
        missing = [u.key for u in units if not self.done(u)]
        if missing:
            raise SweepConfigError(f"{len(missing)} unit(s) not done yet, e.g. {missing[0]}")
        table = pa.concat_tables([pq.read_table(self.path(u)) for u in units])
        table = table.cast(RESULTS_SCHEMA).sort_by(_SORT).replace_schema_metadata(
            {"v2vsim.sweep.config_id": self.config.config_id})
        atomic_write_bytes(self.out / RESULTS, _table_bytes(table))
        return self.out / RESULTS


def _versions() -> dict[str, str]:
    from importlib import metadata
    out = {}
    for name in ("v2vsim", "asn1tools", "numpy", "torch", "simpy", "pyproj", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        done = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None
