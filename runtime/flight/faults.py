"""Faults in mid-flight (the scenario's ``[[faults]]`` entries) as per-controller-sample arrays.

Entry types (times and durations in s, offsets ``[dx, dy, dz]`` in m):

- ``teleport`` (``time``, ``offset``): the true position jumps by ``offset`` at ``time``;
- ``measurement_offset`` (``time``, ``offset``): the measured position is biased by ``offset``
  from ``time`` on;
- ``outlier`` (``time``, ``offset``): one measurement (the sample at ``time``) is off by ``offset``;
- ``dropout`` (``time``, ``duration``): the measurements are NaN for ``duration``;
- ``clock_step`` (``time``, ``step``): the controller's timestamps jump by ``step`` from ``time``
  on (negative: back in time);
- ``clock_freeze`` (``time``, ``duration``): the timestamps stay at their value at ``time`` for
  ``duration``, then resume the running clock;
- ``restart`` (``time``): the controller is re-initialised (``reset()``; ``qp_init``) at ``time``
  and flies on from the state the vehicle is in.

None of these is in the paper; they probe the robustness of the sampled loop. A fault acts from
the first controller sample ``k`` with ``k dt >= time``; a fault of ``duration`` d covers the
samples with ``k dt < time + d`` (at least one). Entries are applied in the order given (a clock
step and a freeze compose that way). :func:`parse_faults` validates the entries (``ValueError``
naming ``faults[i].<field>``); :func:`fault_schedule` turns them into a :class:`FaultSchedule`,
which both flight engines consume (``quadpath.simulate`` and ``quadpath.flight.engine``): in a
sample, the teleport acts on the plant state first, then the restart, then the measurement is
taken (true position, yaw wrapped to (-pi, pi], noise added, then the offset, then the dropout)
with the scheduled timestamp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["FAULT_TYPES", "Fault", "FaultSchedule", "fault_schedule", "parse_faults"]

FAULT_TYPES: dict[str, tuple[str, ...]] = {
    "teleport": ("offset",),
    "measurement_offset": ("offset",),
    "outlier": ("offset",),
    "dropout": ("duration",),
    "clock_step": ("step",),
    "clock_freeze": ("duration",),
    "restart": (),
}
"""Fault type -> the keys it needs besides ``type`` and ``time``."""

_TOLERANCE = 1e-9  # of a sample period: a fault at 8.0 s acts at the sample 8.0 / dt


@dataclass(frozen=True)
class Fault:
    """One validated ``[[faults]]`` entry (unused fields are None)."""

    type: str
    time: float
    offset: tuple[float, float, float] | None = None
    duration: float | None = None
    step: float | None = None


def _number(field: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{field}: expected a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{field}: expected a positive number of seconds, got {value!r}")
    if nonnegative and value < 0:
        raise ValueError(f"{field}: expected a time >= 0 s, got {value!r}")
    return float(value)


def _offset(field: str, value: Any) -> tuple[float, float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 3):
        raise ValueError(f"{field}: expected [dx, dy, dz] in m, got {value!r}")
    x, y, z = (_number(field, v) for v in value)
    return (x, y, z)


def parse_faults(entries: Sequence[Mapping[str, Any]] | None, field: str = "faults") -> tuple[Fault, ...]:
    """Validate ``[[faults]]`` entries (a list of tables); errors name ``faults[i].<key>``."""
    if entries is None:
        return ()
    if isinstance(entries, Mapping) or not isinstance(entries, (list, tuple)):
        raise ValueError(f"{field}: expected a list of tables ([[faults]] entries), got {entries!r}")
    faults = []
    for i, entry in enumerate(entries):
        name = f"{field}[{i}]"
        if isinstance(entry, Fault):
            faults.append(entry)
            continue
        if not isinstance(entry, Mapping):
            raise ValueError(f"{name}: expected a table with type and time, got {entry!r}")
        kind = entry.get("type")
        if kind not in FAULT_TYPES:
            raise ValueError(f"{name}.type: expected one of {', '.join(FAULT_TYPES)}, got {kind!r}")
        needed = FAULT_TYPES[kind]
        for key in entry:
            if key not in ("type", "time", *needed):
                raise ValueError(f"{name}.{key}: unknown key for a {kind} fault "
                                 f"(keys: type, time{''.join(', ' + k for k in needed)})")
        for key in ("time", *needed):
            if key not in entry:
                raise ValueError(f"{name}.{key}: required for a {kind} fault")
        values: dict[str, Any] = {"time": _number(f"{name}.time", entry["time"], nonnegative=True)}
        if "offset" in needed:
            values["offset"] = _offset(f"{name}.offset", entry["offset"])
        if "duration" in needed:
            values["duration"] = _number(f"{name}.duration", entry["duration"], positive=True)
        if "step" in needed:
            values["step"] = _number(f"{name}.step", entry["step"])
        faults.append(Fault(type=kind, **values))
    return tuple(faults)


@dataclass(frozen=True)
class FaultSchedule:
    """Per-controller-sample arrays, sample k at ``k dt``, k = 0..n (``n + 1`` rows).

    Attributes:
        offset: (n + 1, 3) added to the measured position (after the noise).
        dropout: (n + 1,) bool, the measurement is NaN.
        clock: (n + 1,) the controller's timestamps (``k dt`` without clock faults).
        restart: (n + 1,) bool, the controller is re-initialised before the sample.
        teleport: (n + 1, 3) jump of the true position at the start of the sample.
        events: ``(type, time, first sample)`` of every fault, for the result's meta.
    """

    offset: np.ndarray
    dropout: np.ndarray
    clock: np.ndarray
    restart: np.ndarray
    teleport: np.ndarray
    events: tuple[tuple[str, float, int], ...]

    @property
    def measurement_faults(self) -> bool:
        """Whether any measurement (offset, dropout, clock) differs from the fault-free one."""
        return bool(self.offset.any() or self.dropout.any()
                    or any(f[0] in ("clock_step", "clock_freeze") for f in self.events))


def _first_sample(t: float, dt: float) -> int:
    return max(0, math.ceil(t / dt - _TOLERANCE))


def fault_schedule(faults: Sequence[Fault | Mapping[str, Any]], n: int, dt: float,
                   field: str = "faults") -> FaultSchedule:
    """The schedule of ``faults`` over the samples ``0..n`` of period ``dt`` (a flight of
    ``n dt`` s). A fault whose time lies after the flight is an error naming its ``time``."""
    faults = parse_faults(list(faults), field)
    if not (isinstance(n, int) and n >= 0):
        raise ValueError(f"n: expected a number of samples >= 0, got {n!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive sample time in s, got {dt!r}")
    offset = np.zeros((n + 1, 3))
    dropout = np.zeros(n + 1, dtype=bool)
    clock = np.arange(n + 1) * float(dt)
    restart = np.zeros(n + 1, dtype=bool)
    teleport = np.zeros((n + 1, 3))
    events = []
    for i, f in enumerate(faults):
        k0 = _first_sample(f.time, dt)
        if k0 > n:
            raise ValueError(f"{field}[{i}].time: {f.time:g} s is after the end of the flight "
                             f"({n * dt:g} s)")
        k1 = max(k0 + 1, _first_sample(f.time + f.duration, dt)) if f.duration is not None else k0 + 1
        if f.type == "teleport":
            teleport[k0] += f.offset
        elif f.type == "measurement_offset":
            offset[k0:] += f.offset
        elif f.type == "outlier":
            offset[k0] += f.offset
        elif f.type == "dropout":
            dropout[k0:k1] = True
        elif f.type == "clock_step":
            clock[k0:] += f.step
        elif f.type == "clock_freeze":
            clock[k0:k1] = clock[k0]
        else:
            restart[k0] = True
        events.append((f.type, f.time, k0))
    return FaultSchedule(offset, dropout, clock, restart, teleport, tuple(events))
