"""Typed reading of a TOML document: one table at a time, field names in every error.

:func:`read_toml` turns text into plain data with bounds on size and nesting (a hostile file
fails with one line, never a RecursionError). :class:`Table` wraps one TOML table: it remembers
the dotted field name and which keys were read, so unknown keys are errors. The value kinds
(:class:`Number`, :class:`Vector`, ...) check one value each and say what they expect, for error
messages and for the printed schema alike.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from typing import Any

__all__ = [
    "REQUIRED",
    "Boolean",
    "Choice",
    "Integer",
    "Interval",
    "Kind",
    "Number",
    "Points",
    "ScalarOrVector",
    "ScenarioError",
    "Sign",
    "Table",
    "Text",
    "Vector",
    "describe",
    "read_toml",
]

MAX_TEXT_BYTES = 1_000_000
"""Largest scenario file accepted (bytes)."""
MAX_NESTING = 32
"""Deepest nesting of tables and arrays accepted in a scenario file."""
MAX_NUMBER = 1e300
"""Numbers beyond this magnitude are refused (a 400-digit integer is no physical value)."""


class ScenarioError(ValueError):
    """A scenario that cannot be read or has an invalid field (one line naming the field)."""


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default of a field that must be given."""


def describe(value: Any) -> str:
    """A short TOML-like rendering of ``value`` for error messages."""
    if isinstance(value, str):
        return repr(value if len(value) <= 60 else value[:57] + "...")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        inner = ", ".join(describe(v) for v in value[:6])
        return "[" + inner + (", ..." if len(value) > 6 else "") + "]"
    if isinstance(value, int) and abs(value) > MAX_NUMBER:
        return f"an integer of {len(str(abs(value)))} digits"
    return str(value)


def _depth(value: Any) -> int:
    """Nesting depth of lists/dicts, iteratively (no recursion on hostile input)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (list, dict)):
            deepest = max(deepest, level)
            if level > MAX_NESTING:
                return level
            stack.extend((v, level + 1) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def read_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML text; any failure is a one-line :class:`ScenarioError` naming ``source``."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_TEXT_BYTES:
        raise ScenarioError(f"{source}: file larger than {MAX_TEXT_BYTES} bytes")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: TOML syntax error: {str(exc).splitlines()[0]}") from None
    except (RecursionError, MemoryError):
        raise ScenarioError(f"{source}: TOML nested too deeply (at most {MAX_NESTING} levels)") from None
    if _depth(data) > MAX_NESTING:
        raise ScenarioError(f"{source}: TOML nested too deeply (at most {MAX_NESTING} levels)")
    return data


class Table:
    """Reader over one TOML table: raw values with defaults, errors that name the field."""

    def __init__(self, data: Any, name: str, source: str) -> None:
        self.name = name
        self.source = source
        if not isinstance(data, dict):
            raise self.error_at(name, f"expected a table, got {describe(data)}")
        self.data = data
        self.used: set[str] = set()

    def field(self, key: str) -> str:
        """The dotted name of ``key`` in this table."""
        return f"{self.name}.{key}" if self.name else key

    def error_at(self, field_name: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {field_name}: {message}")

    def error(self, key: str, message: str) -> ScenarioError:
        return self.error_at(self.field(key), message)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = REQUIRED) -> Any:
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is REQUIRED:
            raise self.error(key, "missing (required)")
        return default

    def sub(self, key: str, required: bool = False) -> Table:
        return Table(self.raw(key, REQUIRED if required else {}), self.field(key), self.source)

    def unknown(self) -> list[str]:
        return sorted(set(self.data) - self.used)


def _is_number(v: Any) -> bool:
    return (
        isinstance(v, (int, float))
        and not isinstance(v, bool)
        and abs(v) <= MAX_NUMBER
        and math.isfinite(v)
    )


def _unit(unit: str) -> str:
    return f" in {unit}" if unit else ""


class Kind:
    """How one field's value is checked: ``read`` returns the value or raises naming the field;
    ``doc`` is the short type shown by the printed schema."""

    doc = "value"

    def read(self, t: Table, key: str, default: Any, unit: str = "") -> Any:
        value = t.raw(key, default)
        if value is None:
            return None
        if value is default and default is not REQUIRED:
            return default
        return self.check(t, key, value, unit)

    def check(self, t: Table, key: str, value: Any, unit: str) -> Any:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class Number(Kind):
    """A finite number, optionally bounded: ``positive`` (> 0), ``nonnegative`` (>= 0),
    ``above`` (exclusive lower bound), ``below`` (exclusive upper bound), ``at_most``."""

    positive: bool = False
    nonnegative: bool = False
    above: float | None = None
    below: float | None = None
    at_most: float | None = None

    @property
    def expected(self) -> str:
        kind = "a positive number" if self.positive else (
            "a non-negative number" if self.nonnegative else "a number"
        )
        bounds = []
        if self.above is not None:
            bounds.append(f"above {self.above:g}")
        if self.below is not None:
            bounds.append(f"below {self.below:g}")
        if self.at_most is not None:
            bounds.append(f"at most {self.at_most:g}")
        return kind + (" " + " and ".join(bounds) if bounds else "")

    @property
    def doc(self) -> str:  # type: ignore[override]
        return self.expected.removeprefix("a ")

    def check(self, t: Table, key: str, value: Any, unit: str) -> float:
        bad = (
            not _is_number(value)
            or (self.positive and value <= 0)
            or (self.nonnegative and value < 0)
            or (self.above is not None and value <= self.above)
            or (self.below is not None and value >= self.below)
            or (self.at_most is not None and value > self.at_most)
        )
        if bad:
            raise t.error(key, f"expected {self.expected}{_unit(unit)}, got {describe(value)}")
        return float(value)


@dataclass(frozen=True)
class Integer(Kind):
    """An integer in [minimum, maximum]."""

    minimum: int = 0
    maximum: int = 2**63 - 1

    @property
    def doc(self) -> str:  # type: ignore[override]
        return f"integer >= {self.minimum}"

    def check(self, t: Table, key: str, value: Any, unit: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not (
            self.minimum <= value <= self.maximum
        ):
            raise t.error(
                key,
                f"expected an integer from {self.minimum} to {self.maximum}, got {describe(value)}",
            )
        return int(value)


class Boolean(Kind):
    doc = "true | false"

    def check(self, t: Table, key: str, value: Any, unit: str) -> bool:
        if not isinstance(value, bool):
            raise t.error(key, f"expected true or false, got {describe(value)}")
        return value


@dataclass(frozen=True)
class Text(Kind):
    """A non-empty string (``what`` says which, e.g. "an expression in s (a string)")."""

    what: str = "a string"
    max_length: int = 2000

    @property
    def doc(self) -> str:  # type: ignore[override]
        return self.what.removeprefix("a ").removeprefix("an ")

    def check(self, t: Table, key: str, value: Any, unit: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise t.error(key, f"expected {self.what}, got {describe(value)}")
        if len(value) > self.max_length:
            raise t.error(key, f"expected {self.what} of at most {self.max_length} characters")
        return value.strip()


@dataclass(frozen=True)
class Choice(Kind):
    """One of ``choices`` (strings)."""

    choices: tuple[str, ...]

    @property
    def doc(self) -> str:  # type: ignore[override]
        return " | ".join(f'"{c}"' for c in self.choices)

    def check(self, t: Table, key: str, value: Any, unit: str) -> str:
        if not isinstance(value, str) or value not in self.choices:
            options = ", ".join(f'"{c}"' for c in self.choices)
            raise t.error(key, f"expected one of {options}, got {describe(value)}")
        return value


class Sign(Kind):
    doc = "1 | -1"

    def check(self, t: Table, key: str, value: Any, unit: str) -> int:
        if isinstance(value, bool) or value not in (1, -1):
            raise t.error(key, f"expected 1 or -1, got {describe(value)}")
        return int(value)


@dataclass(frozen=True)
class Vector(Kind):
    """A list of ``length`` finite numbers (all > 0 with ``positive``)."""

    length: int
    positive: bool = False

    @property
    def doc(self) -> str:  # type: ignore[override]
        names = "x, y, z" if self.length == 3 else ", ".join(f"v{i + 1}" for i in range(self.length))
        return f"[{names}]" + (" (each > 0)" if self.positive else "")

    def check(self, t: Table, key: str, value: Any, unit: str) -> tuple[float, ...]:
        ok = (
            isinstance(value, list)
            and len(value) == self.length
            and all(_is_number(v) and (v > 0 or not self.positive) for v in value)
        )
        if not ok:
            kind = "positive numbers" if self.positive else "numbers"
            raise t.error(
                key, f"expected a list of {self.length} {kind}{_unit(unit)}, got {describe(value)}"
            )
        return tuple(float(v) for v in value)


@dataclass(frozen=True)
class ScalarOrVector(Kind):
    """A positive number (used for every channel) or a list of ``length`` positive numbers."""

    length: int

    @property
    def doc(self) -> str:  # type: ignore[override]
        return f"number > 0 or a list of {self.length} numbers > 0"

    def check(self, t: Table, key: str, value: Any, unit: str) -> tuple[float, ...]:
        if _is_number(value) and value > 0:
            return (float(value),) * self.length
        if isinstance(value, list):
            return Vector(self.length, positive=True).check(t, key, value, unit)
        raise t.error(
            key,
            f"expected a positive number or a list of {self.length} positive numbers{_unit(unit)}, "
            f"got {describe(value)}",
        )


class Interval(Kind):
    doc = "[a, b] with a < b"

    def check(self, t: Table, key: str, value: Any, unit: str) -> tuple[float, float]:
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(_is_number(v) for v in value)
            and value[0] < value[1]
        )
        if not ok:
            raise t.error(key, f"expected [a, b] with numbers a < b, got {describe(value)}")
        return (float(value[0]), float(value[1]))


@dataclass(frozen=True)
class Points(Kind):
    """A list of at least ``minimum`` points [x, y, z] (at most ``maximum``)."""

    minimum: int
    maximum: int = 10_000

    @property
    def doc(self) -> str:  # type: ignore[override]
        return f"[[x, y, z], ...] (at least {self.minimum} points)"

    def check(self, t: Table, key: str, value: Any, unit: str) -> tuple[tuple[float, ...], ...]:
        ok = (
            isinstance(value, list)
            and self.minimum <= len(value) <= self.maximum
            and all(isinstance(p, list) and len(p) == 3 and all(map(_is_number, p)) for p in value)
        )
        if not ok:
            raise t.error(
                key,
                f"expected a list of {self.minimum} to {self.maximum} points [x, y, z]"
                f"{_unit(unit)}, got {describe(value)}",
            )
        return tuple((float(p[0]), float(p[1]), float(p[2])) for p in value)
