"""The campaign file: TOML in, a validated :class:`Campaign` out (schema in the package docstring).

Only the campaign's own tables are checked here (types, distributions, names); every value a
flight receives is validated as a scenario field by :func:`quadpath.campaign.draws.plan_flights`
before any flight. Errors are :class:`CampaignError` with one line naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from quadpath.scenario import ScenarioError

DISTRIBUTIONS = {
    "uniform": "[a, b] with a <= b",
    "normal": "[mean, std] with std >= 0",
    "choice": "a non-empty list of values",
    "integers": "[low, high] with integers low <= high (inclusive), e.g. a seed",
}
"""Draw kinds of ``[campaign.draw]``: ``key = {kind = arguments}``."""

THRESHOLD_KEYS = ("dist_max", "speed_error_max", "yaw_error_max_deg")
"""Keys of a ``[campaign.thresholds.<name>]`` table (as in the scenario's ``[objective]``)."""


class CampaignError(ScenarioError):
    """A campaign file that cannot be read or has an invalid key (the message names it); a
    :class:`quadpath.scenario.ScenarioError`, so the CLI reports it like a bad scenario (exit 2)."""


@dataclass(frozen=True)
class Draw:
    """One ``[campaign.draw]`` entry: ``key`` (a dotted scenario key, or a bare variable name used
    by ``[campaign.set]`` expressions), the distribution ``kind`` and its arguments."""

    key: str
    kind: str
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Base:
    """A base scenario: its name (the file stem), its file and the raw TOML table."""

    name: str
    file: FilePath
    data: dict[str, Any]


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (see the package docstring for the meaning of each field)."""

    name: str
    source: str
    bases: tuple[Base, ...]
    flights: int
    seed: int
    engine: str | None = None
    draws: tuple[Draw, ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    set: dict[str, Any] = field(default_factory=dict)
    thresholds: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def grid_size(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(len(values) for _, values in self.grid)

    @property
    def total_flights(self) -> int:
        """flights x grid points."""
        return self.flights * self.grid_size


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_key(source: str, table: str, key: str) -> None:
    parts = key.split(".")
    if not all(p.isidentifier() for p in parts):
        raise CampaignError(f'{source}: {table}."{key}": expected a dotted scenario key such as '
                            '"initial.offset_e1" or a variable name')


def _column_kind(source: str, where: str, values: list[Any]) -> None:
    """Choice and grid values must share one type (one Parquet column type)."""
    if all(isinstance(v, bool) for v in values) or all(isinstance(v, str) for v in values):
        return
    if all(_is_number(v) for v in values):
        return
    raise CampaignError(f"{source}: {where}: expected values of one kind (all numbers, all strings or "
                        f"all booleans), got {values!r}")


def _parse_draw(source: str, key: str, spec: Any) -> Draw:
    where = f'campaign.draw."{key}"'
    _check_key(source, "campaign.draw", key)
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        kinds = ", ".join(f"{{{k} = {v}}}" for k, v in DISTRIBUTIONS.items())
        raise CampaignError(f"{source}: {where}: expected one of {kinds}, got {spec!r}")
    kind, args = next(iter(spec.items()))
    ok = isinstance(args, list)
    if ok and kind == "uniform":
        ok = len(args) == 2 and all(map(_is_number, args)) and args[0] <= args[1]
    elif ok and kind == "normal":
        ok = len(args) == 2 and all(map(_is_number, args)) and args[1] >= 0
    elif ok and kind == "integers":
        ok = len(args) == 2 and all(map(_is_int, args)) and args[0] <= args[1]
    elif ok:
        ok = len(args) >= 1
        if ok:
            _column_kind(source, where, args)
    if not ok:
        raise CampaignError(f"{source}: {where}: {kind}: expected {DISTRIBUTIONS[kind]}, got {args!r}")
    return Draw(key=key, kind=kind, args=tuple(args))


def _resolve_base(source: str, entry: Any, folder: FilePath) -> Base:
    """A scenario file (relative to the campaign's folder) or a built-in scenario name."""
    from quadpath.scenario import resolve_scenario

    if not isinstance(entry, str) or not entry.strip():
        raise CampaignError(f"{source}: campaign.base: expected scenario names or files, got {entry!r}")
    local = folder / entry
    try:
        file = local if local.is_file() else resolve_scenario(entry)
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except ScenarioError as exc:
        raise CampaignError(f"{source}: campaign.base: {exc}") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CampaignError(f"{source}: campaign.base: cannot read {entry!r}: {exc}") from None
    return Base(name=file.stem, file=file, data=data)


def parse_campaign(data: dict[str, Any] | str, source: str = "campaign.toml",
                   folder: FilePath | None = None) -> Campaign:
    """Validate a campaign given as TOML text or a dict; base files are looked up relative to
    ``folder`` (default: the current directory). Raises :class:`CampaignError`."""
    if isinstance(data, str):
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise CampaignError(f"{source}: TOML syntax error: {exc}") from None
    folder = FilePath.cwd() if folder is None else folder
    unknown = sorted(set(data) - {"campaign"})
    if unknown:
        raise CampaignError(f"{source}: {unknown[0]}: unknown table (everything lives under [campaign])")
    top = data.get("campaign")
    if not isinstance(top, dict):
        raise CampaignError(f"{source}: campaign: missing (required table)")
    known = {"name", "description", "base", "flights", "seed", "engine", "draw", "grid", "set", "thresholds"}
    unknown = sorted(set(top) - known)
    if unknown:
        raise CampaignError(f"{source}: campaign.{unknown[0]}: unknown key (known keys: {', '.join(sorted(known))})")
    name = top.get("name", FilePath(source).stem or "campaign")
    if not isinstance(name, str) or not name.strip():
        raise CampaignError(f"{source}: campaign.name: expected a string, got {name!r}")
    if not isinstance(top.get("description", ""), str):
        raise CampaignError(f"{source}: campaign.description: expected a string")
    bases = top.get("base")
    if not isinstance(bases, list) or not bases:
        raise CampaignError(f"{source}: campaign.base: expected a non-empty list of scenario names or files, "
                            f"got {bases!r}")
    resolved = tuple(_resolve_base(source, b, folder) for b in bases)
    names = [b.name for b in resolved]
    if len(set(names)) != len(names):
        raise CampaignError(f"{source}: campaign.base: scenario names must be distinct, got {names}")
    flights = top.get("flights")
    if not _is_int(flights) or flights < 1:
        raise CampaignError(f"{source}: campaign.flights: expected an integer >= 1, got {flights!r}")
    seed = top.get("seed", 0)
    if not _is_int(seed) or seed < 0:
        raise CampaignError(f"{source}: campaign.seed: expected an integer >= 0, got {seed!r}")
    engine = top.get("engine")
    if engine is not None and (not isinstance(engine, str) or not engine.strip()):
        raise CampaignError(f"{source}: campaign.engine: expected an engine name (a string), got {engine!r}")
    tables = {}
    for key in ("draw", "grid", "set", "thresholds"):
        tables[key] = top.get(key, {})
        if not isinstance(tables[key], dict):
            raise CampaignError(f"{source}: campaign.{key}: expected a table, got {tables[key]!r}")
    draws = tuple(_parse_draw(source, k, v) for k, v in tables["draw"].items())
    grid = []
    for key, values in tables["grid"].items():
        _check_key(source, "campaign.grid", key)
        if not isinstance(values, list) or not values:
            raise CampaignError(f'{source}: campaign.grid."{key}": expected a non-empty list of values, got {values!r}')
        _column_kind(source, f'campaign.grid."{key}"', values)
        grid.append((key, tuple(values)))
    for key in tables["set"]:
        _check_key(source, "campaign.set", key)
    overlap = (set(tables["draw"]) & set(tables["grid"])) | (set(tables["set"]) & (set(tables["draw"]) | set(tables["grid"])))
    if overlap:
        raise CampaignError(f'{source}: campaign."{min(overlap)}": given in more than one of draw, grid, set')
    thresholds: dict[str, dict[str, float]] = {}
    for tname, table in tables["thresholds"].items():
        where = f"campaign.thresholds.{tname}"
        if not tname.isidentifier() or tname == "objective_5":
            raise CampaignError(f"{source}: {where}: expected a name made of letters, digits and _ "
                                "(not objective_5: the columns of the base scenarios' own objective)")
        if not isinstance(table, dict) or set(table) != set(THRESHOLD_KEYS) or not all(
                _is_number(v) and v > 0 for v in table.values()):
            raise CampaignError(f"{source}: {where}: expected positive numbers for exactly "
                                f"{', '.join(THRESHOLD_KEYS)}, got {table!r}")
        thresholds[tname] = {k: float(v) for k, v in table.items()}
    return Campaign(name=name.strip(), source=source, bases=resolved, flights=flights, seed=seed,
                    engine=engine, draws=draws, grid=tuple(grid), set=dict(tables["set"]), thresholds=thresholds)


def load_campaign(file: str | FilePath) -> Campaign:
    """Read and validate a campaign file (base files relative to its folder). Raises :class:`CampaignError`."""
    file = FilePath(file)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError(f"{file}: no such campaign file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{file}: cannot read: {exc}") from None
    return parse_campaign(text, source=str(file), folder=file.resolve().parent)
