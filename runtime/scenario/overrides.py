"""Dotted-key overrides of a scenario: ``path.radius=2``, ``disturbances.wind[0].start=3``.

An override replaces (or adds) one value in the TOML data before validation, so an overridden
scenario is checked exactly like a file (:func:`quadpath.scenario.parse.parse_scenario`): a bad
value or an unknown key is a :class:`ScenarioError` naming the field.

- :func:`parse_assignment` reads ``"section.key=value"`` (the CLI's ``--set``): the value is a
  TOML value (``2``, ``[0, 0, 1]``, ``"cos(s)"``, ``true``); text that is no TOML value is taken
  as a string, so ``--set path.x=cos(s)`` works without quotes.
- :func:`apply_overrides` applies ``{dotted key: value}`` to a copy of the data.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from quadpath.scenario.reader import ScenarioError, describe

__all__ = ["apply_overrides", "parse_assignment", "parse_assignments"]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)(?:\[(\d{1,4})\])?$")


def _parts(key: str) -> list[tuple[str, int | None]]:
    parts = []
    for piece in key.split("."):
        m = _PART.match(piece)
        if m is None:
            raise ScenarioError(
                f"--set {key}: expected a dotted key such as path.radius or "
                "disturbances.wind[0].start"
            )
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return parts


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"section.key=value"`` -> ``("section.key", value)`` (value parsed as TOML, else a string)."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {text}: expected section.key=value, e.g. reference.speed=0.5")
    _parts(key)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw
    return key, value


def parse_assignments(texts: Iterable[str]) -> dict[str, Any]:
    """Several ``--set`` texts; a later one for the same key wins."""
    return dict(parse_assignment(t) for t in texts)


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the TOML ``data`` with each dotted key set to its value (tables created as
    needed; ``name[i]`` indexes an array of tables, ``i`` up to its length to append)."""
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = _parts(key)
        node: Any = out
        for depth, (name, index) in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(p for p, _ in parts[: depth + 1])
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {key}: {where.rpartition('.')[0]} is not a table")
            if index is None:
                if last:
                    node[name] = copy.deepcopy(value)
                else:
                    node = node.setdefault(name, {})
                continue
            array = node.setdefault(name, [])
            if isinstance(array, dict):
                array = node[name] = [array]
            if not isinstance(array, list) or index > len(array):
                raise ScenarioError(
                    f"--set {key}: {where} out of range ({name} has "
                    f"{len(array) if isinstance(array, list) else describe(array)} entries)"
                )
            if index == len(array):
                array.append({})
            if last:
                array[index] = copy.deepcopy(value)
            else:
                node = array[index]
    return out
