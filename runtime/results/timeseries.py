"""The one timeseries writer: named 1-D columns as CSV with a header line, one row per sample,
full double precision (``repr`` of each float, so a file reads back bit for bit)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

import numpy as np


def write_timeseries(columns: Mapping[str, np.ndarray], file: str | Path | IO[str],
                     order: Sequence[str] = ()) -> str | Path | IO[str]:
    """Write ``columns`` (name -> 1-D array, all of one length, first ``"t"``-long) to ``file``
    (a path or an open text file): the names of ``order`` first (each must be present), then
    the other columns in their mapping order. Returns ``file``."""
    missing = [c for c in order if c not in columns]
    if missing:
        raise ValueError(f"timeseries: missing column(s) {', '.join(missing)}")
    names = list(order) + [c for c in columns if c not in order]
    if not names:
        raise ValueError("timeseries: expected at least one column")
    n = len(columns[names[0]])
    try:
        data = np.column_stack([np.asarray(columns[c], dtype=float).reshape(n) for c in names])
    except ValueError:
        lengths = {c: np.size(columns[c]) for c in names}
        raise ValueError(f"timeseries: expected columns of one length, got {lengths}") from None
    if hasattr(file, "write"):
        _write(file, names, data)
        return file
    path = Path(file)
    with path.open("w", newline="", encoding="utf-8") as fh:
        _write(fh, names, data)
    return path


def _write(fh: IO[str], names: list[str], data: np.ndarray) -> None:
    writer = csv.writer(fh, lineterminator="\n")
    writer.writerow(names)
    for row in data.tolist():
        writer.writerow([repr(v) for v in row])
