"""The campaign's result store: ``DIR/flights.parquet``, a Parquet dataset (a folder of part
files, one per batch of finished flights) read as one table by ``pyarrow.parquet.read_table``
or ``pandas.read_parquet``.

Each part is written to a temporary name and renamed into place, so a run that is killed keeps
every batch it finished; a rerun reads the flights already stored and flies only the others.
One row per flight: ``flight``, ``base``, one column per drawn or grid key (dotted names), the
metrics of :data:`METRICS`, ``objective_5_broken`` (the criteria of objective (5) a miss breaks:
``dist``, ``speed``, ``yaw`` joined by ``+``; empty when met, null when the flight raised),
``<name>_met`` and ``<name>_broken`` per ``[campaign.thresholds.<name>]``, ``wall_s`` (seconds
the flight took on its worker) and ``error`` (null, or why the flight stopped).
"""

from __future__ import annotations

import os
import pathlib
import uuid
from collections.abc import Sequence
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
from quadpath.campaign.spec import Campaign

DATASET = "flights.parquet"

METRICS = (
    ("objective_5_met", pa.bool_()),
    ("diverged", pa.bool_()),
    ("max_dist_after_transient", pa.float64()),
    ("max_speed_error_after_transient", pa.float64()),
    ("max_yaw_error_after_transient", pa.float64()),
    ("rotor_saturation_fraction", pa.float64()),
)
"""Metric columns, as :func:`quadpath.results.metrics.summarize` names them (m, m/s, rad, fraction)."""


def _value_type(values: Sequence[Any]) -> pa.DataType:
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, str) for v in values):
        return pa.string()
    return pa.float64()


def schema(campaign: Campaign) -> pa.Schema:
    """The Parquet schema of a campaign's rows (fixed, so every part reads as one table)."""
    fields = [pa.field("flight", pa.int64()), pa.field("base", pa.string())]
    for d in campaign.draws:
        kind = pa.int64() if d.kind == "integers" else _value_type(d.args) if d.kind == "choice" else pa.float64()
        fields.append(pa.field(d.key, kind))
    fields += [pa.field(k, _value_type(v)) for k, v in campaign.grid]
    fields += [pa.field(name, kind) for name, kind in METRICS]
    fields.append(pa.field("objective_5_broken", pa.string()))
    for name in campaign.thresholds:
        fields += [pa.field(f"{name}_met", pa.bool_()), pa.field(f"{name}_broken", pa.string())]
    fields += [pa.field("wall_s", pa.float64()), pa.field("error", pa.string())]
    return pa.schema(fields)


def dataset_dir(out_dir: str | os.PathLike) -> pathlib.Path:
    """``out_dir/flights.parquet``."""
    return pathlib.Path(out_dir) / DATASET


def read_rows(out_dir: str | os.PathLike) -> pa.Table | None:
    """Every stored row sorted by flight (None before the first batch)."""
    folder = dataset_dir(out_dir)
    parts = sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []
    if not parts:
        return None
    table = pa.concat_tables([pq.read_table(p) for p in parts], promote_options="default")
    return table.sort_by("flight")


def done_flights(out_dir: str | os.PathLike) -> set[int]:
    """Indices of the flights already stored."""
    table = read_rows(out_dir)
    return set() if table is None else set(table.column("flight").to_pylist())


def append_rows(out_dir: str | os.PathLike, rows: Sequence[dict[str, Any]], table_schema: pa.Schema) -> pathlib.Path:
    """Write one batch of rows as a new part file (atomic rename); returns its path."""
    folder = dataset_dir(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(list(rows), schema=table_schema)
    name = f"part-{min(r['flight'] for r in rows):08d}-{uuid.uuid4().hex[:8]}.parquet"
    tmp = folder / f".{name}.tmp"
    pq.write_table(table, tmp)
    final = folder / name
    os.replace(tmp, final)
    return final
