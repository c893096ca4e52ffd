"""The trajectory data model every stage shares, and its on-disk form (a folder).

A dataset holds scenarios; a scenario holds vehicles; each vehicle a 10 Hz series. On disk:

* ``trajectories.parquet``: one row per vehicle per time step (:data:`TRAJECTORY_SCHEMA`);
* ``scenarios.parquet``: one row per scenario (:data:`SCENARIO_SCHEMA`);
* ``meta.json``: schema version, source, generator version, seed and free-form settings.

Missing signals are nulls, never zeros (NGSIM has no steering wheel angle; BSM logs have no
lane). Units are in the column names. Writing is deterministic: the same tables give the
same bytes, so a seeded generator's output can be compared file for file.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

__all__ = [
    "SCHEMA_VERSION", "TRAJECTORY_SCHEMA", "SCENARIO_SCHEMA", "ROLES", "PHASES",
    "SCENARIO_KINDS", "Dataset", "DatasetError", "read_dataset", "write_dataset",
    "scenario_key",
]

SCHEMA_VERSION = 1

ROLES = ("host", "remote")
"""Vehicle roles: the host receives the BSMs, remotes send them."""
PHASES = ("intention", "preparation", "transition", "completion")
"""The paper's four cut-in phases (null outside a maneuver or where unknown)."""
SCENARIO_KINDS = ("cut_in", "lane_keep", "lane_change_away", "following", "recorded")
"""What a scenario shows; ``recorded`` is real data not (yet) classified."""

TRAJECTORY_SCHEMA = pa.schema([
    pa.field("scenario_id", pa.string(), nullable=False),
    pa.field("vehicle_id", pa.int32(), nullable=False),
    pa.field("role", pa.string(), nullable=False),
    pa.field("t_s", pa.float64(), nullable=False),          # time in the scenario [s]
    pa.field("x_m", pa.float64(), nullable=False),          # local ENU east [m]
    pa.field("y_m", pa.float64(), nullable=False),          # local ENU north [m]
    pa.field("lat_deg", pa.float64()),                      # WGS-84 latitude [deg]
    pa.field("lon_deg", pa.float64()),                      # WGS-84 longitude [deg]
    pa.field("elev_m", pa.float64()),                       # ellipsoidal height [m]
    pa.field("speed_mps", pa.float64()),                    # [m/s]
    pa.field("heading_deg", pa.float64()),                  # clockwise from north [deg]
    pa.field("steering_wheel_deg", pa.float64()),           # positive right [deg]
    pa.field("yaw_rate_dps", pa.float64()),                 # positive clockwise [deg/s]
    pa.field("accel_lon_mps2", pa.float64()),               # forward positive [m/s^2]
    pa.field("accel_lat_mps2", pa.float64()),               # positive right [m/s^2]
    pa.field("accel_vert_mps2", pa.float64()),              # up positive [m/s^2]
    pa.field("length_m", pa.float64()),                     # vehicle length [m]
    pa.field("width_m", pa.float64()),                      # vehicle width [m]
    pa.field("lane", pa.int16()),                           # lane index, 0 = rightmost
    pa.field("phase", pa.string()),                         # one of PHASES, or null
    pa.field("msg_cnt", pa.int16()),                        # BSM msgCnt of real logs
], metadata={"v2vsim.schema_version": str(SCHEMA_VERSION)})
"""Columns of ``trajectories.parquet``, in order; only the first six are never null."""

SCENARIO_SCHEMA = pa.schema([
    pa.field("scenario_id", pa.string(), nullable=False),
    pa.field("kind", pa.string(), nullable=False),          # one of SCENARIO_KINDS
    pa.field("origin_lat_deg", pa.float64(), nullable=False),
    pa.field("origin_lon_deg", pa.float64(), nullable=False),
    pa.field("origin_height_m", pa.float64(), nullable=False),
    pa.field("source", pa.string(), nullable=False),        # "synthetic", "ngsim:US-101", ...
    pa.field("host_id", pa.int32()),                        # vehicle_id of the host, if any
    pa.field("maneuver_id", pa.int32()),                    # vehicle_id of the maneuvering one
    pa.field("params_json", pa.string()),                   # generator parameters, JSON
], metadata={"v2vsim.schema_version": str(SCHEMA_VERSION)})
"""Columns of ``scenarios.parquet``."""


def scenario_key(scenario_id: str) -> int:
    """A stable 63-bit number of a scenario id: the spawn key of its seed streams (channel,
    sensors, drop-aware draws), so a scenario's random draws never depend on the others."""
    return int.from_bytes(hashlib.blake2b(scenario_id.encode(), digest_size=8).digest(),
                          "big") >> 1


class DatasetError(ValueError):
    """A dataset folder or table does not have the shape of the data model."""


@dataclass
class Dataset:
    """Trajectories, scenarios and metadata, as Arrow tables in the schemas above."""

    trajectories: pa.Table
    scenarios: pa.Table
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.trajectories = conform(self.trajectories, TRAJECTORY_SCHEMA, "trajectories")
        self.scenarios = conform(self.scenarios, SCENARIO_SCHEMA, "scenarios")
        _check_values(self)

    @property
    def scenario_ids(self) -> list[str]:
        return self.scenarios.column("scenario_id").to_pylist()

    def select(self, scenario_ids) -> Dataset:
        """The dataset of only the scenarios named in ``scenario_ids`` (rows keep their
        order; ids that are not in it are ignored)."""
        wanted = pa.array(sorted(set(scenario_ids)), pa.string())
        return Dataset(
            self.trajectories.filter(pc.is_in(self.trajectories.column("scenario_id"), wanted)),
            self.scenarios.filter(pc.is_in(self.scenarios.column("scenario_id"), wanted)),
            self.meta)


def conform(table: pa.Table, schema: pa.Schema, what: str) -> pa.Table:
    """`table` with exactly `schema`'s columns in order (absent nullable ones as nulls).

    Raises DatasetError naming a missing required column, an unknown column or a column
    whose values cannot be cast to the schema's type.
    """
    unknown = [name for name in table.column_names if name not in schema.names]
    if unknown:
        raise DatasetError(f"{what}: unknown column(s) {', '.join(unknown)}; expected "
                           f"{', '.join(schema.names)}")
    columns = []
    for spec in schema:
        if spec.name in table.column_names:
            column = table.column(spec.name)
            try:
                column = column.cast(spec.type)
            except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
                raise DatasetError(f"{what}.{spec.name}: cannot be read as {spec.type}: "
                                   f"{exc}") from None
            if not spec.nullable and column.null_count:
                raise DatasetError(f"{what}.{spec.name}: {column.null_count} null value(s) "
                                   f"in a column that must always be present")
        elif spec.nullable:
            column = pa.nulls(table.num_rows, spec.type)
        else:
            raise DatasetError(f"{what}: required column {spec.name} is missing")
        columns.append(column)
    return pa.Table.from_arrays(columns, schema=schema)


def _check_values(ds: Dataset) -> None:
    for table, name, allowed in ((ds.trajectories, "role", ROLES),
                                 (ds.trajectories, "phase", PHASES),
                                 (ds.scenarios, "kind", SCENARIO_KINDS)):
        values = pc.unique(table.column(name).drop_null()).to_pylist()
        bad = sorted(set(values) - set(allowed))
        if bad:
            raise DatasetError(f"{name}: {bad[0]!r} is not one of {', '.join(allowed)}")
    known = set(ds.scenarios.column("scenario_id").to_pylist())
    used = set(pc.unique(ds.trajectories.column("scenario_id")).to_pylist())
    if used - known:
        raise DatasetError(f"trajectories.scenario_id: {sorted(used - known)[0]!r} has no row "
                           f"in scenarios")


def write_dataset(ds: Dataset, folder: str | Path) -> Path:
    """Write `ds` into `folder` (created if needed); deterministic bytes."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    options = dict(compression="zstd", write_statistics=True, use_dictionary=True)
    meta = {"schema_version": SCHEMA_VERSION, **ds.meta}
    meta_json = json.dumps(meta, indent=2, sort_keys=True) + "\n"
    for name, table in (("trajectories", ds.trajectories), ("scenarios", ds.scenarios)):
        # Each Parquet file carries meta.json too, so a file on its own still says which
        # source, generator version and seed made it.
        stamped = table.replace_schema_metadata({**table.schema.metadata,
                                                 b"v2vsim.meta": meta_json.encode()})
        pq.write_table(stamped, folder / f"{name}.parquet", **options)
    (folder / "meta.json").write_text(meta_json, encoding="utf-8")
    return folder


def read_dataset(folder: str | Path) -> Dataset:
    """Read a dataset folder, checking its schema version and columns."""
    folder = Path(folder)
    paths = {name: folder / name for name in ("trajectories.parquet", "scenarios.parquet",
                                              "meta.json")}
    missing = [name for name, path in paths.items() if not path.is_file()]
    if missing:
        raise DatasetError(f"{folder}: not a dataset folder (missing {', '.join(missing)})")
    meta = json.loads(paths["meta.json"].read_text(encoding="utf-8"))
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DatasetError(f"{folder}/meta.json: schema_version {version!r}; this v2vsim "
                           f"reads {SCHEMA_VERSION}")
    meta.pop("schema_version")
    return Dataset(pq.read_table(paths["trajectories.parquet"]),
                   pq.read_table(paths["scenarios.parquet"]), meta)
