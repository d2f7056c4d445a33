"""Malformed scenario files, generated: every one must make ``quadpath simulate`` exit with status
2 and one line on stderr naming the field, write nothing, and finish within 10 s (no hang).

The cases come from three sources: wrong values for every field of the schema table (so a new
field is covered as soon as it is declared), structural damage to the file, and values that are
valid one by one but not together or not for the built path.
"""

from __future__ import annotations

import copy
import json
import math
import time
from typing import Any

import pytest
from quadpath import cli
from quadpath.scenario.reader import (
    Boolean,
    Choice,
    Integer,
    Interval,
    Number,
    Points,
    ScalarOrVector,
    Sign,
    Text,
    Vector,
)
from quadpath.scenario.schema import SCHEMA

BASE: dict[str, Any] = {
    "name": "malformed",
    "path": {"type": "circle", "radius": 1.5},
    "reference": {"speed": 1.0},
    "simulation": {"duration": 1.0},
    "initial": {"offset_e1": 0.1, "offset_e2": 0.0},
    "objective": {"transient": 0.5},
}
"""A valid scenario (checked by test_the_base_scenario_is_valid); each case breaks one thing."""

PATHS: dict[str, dict[str, Any]] = {
    "line": {"type": "line", "start": [0, 0, 1], "end": [5, 0, 1]},
    "circle": {"type": "circle"},
    "helix": {"type": "helix"},
    "figure-eight": {"type": "figure-eight"},
    "viviani": {"type": "viviani"},
    "spline": {"type": "spline", "waypoints": [[0, 0, 1], [2, 1, 1], [4, 0, 1.5]]},
    "parametric": {"type": "parametric", "x": "s", "y": "0.1*s", "z": "1", "s_range": [0, 10]},
    "surface": {"type": "surface", "surface1": "x**2 + y**2 - 1", "surface2": "z - 1",
                "start": [1, 0, 1]},
}
FAULTS: dict[str, dict[str, Any]] = {
    "teleport": {"type": "teleport", "time": 0.5, "offset": [0.01, 0, 0]},
    "measurement_offset": {"type": "measurement_offset", "time": 0.5, "offset": [0.01, 0, 0]},
    "outlier": {"type": "outlier", "time": 0.5, "offset": [0.01, 0, 0]},
    "dropout": {"type": "dropout", "time": 0.5, "duration": 0.01},
    "clock_step": {"type": "clock_step", "time": 0.5, "step": 0.01},
    "clock_freeze": {"type": "clock_freeze", "time": 0.5, "duration": 0.01},
    "restart": {"type": "restart", "time": 0.5},
}
WINDS: dict[str, dict[str, Any]] = {
    "constant": {"type": "constant", "force": [0.001, 0, 0]},
    "step": {"type": "step", "force": [0.001, 0, 0], "start": 0.5},
    "sinusoid": {"type": "sinusoid", "force": [0.001, 0, 0], "frequency": 1.0},
    "gust": {"type": "gust", "force": [0.001, 0, 0]},
}


class Raw(str):
    """A TOML token written as is (nan, inf, a 400-digit integer)."""


def _value(v: Any) -> str:
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(data: dict[str, Any]) -> str:
    """TOML text of a scenario dict (tables one level deep, values inline)."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]  # arrays inline
    for name, table in data.items():
        if isinstance(table, dict):
            lines.append(f"[{name}]")
            lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


HUGE = Raw("1" + "0" * 400)


def _bad_values(kind: Any) -> list[Any]:
    """Values the kind must refuse."""
    if isinstance(kind, Number):
        bad = ["1", True, [1.0], Raw("nan"), Raw("inf"), HUGE]
        if kind.positive:
            bad += [0, -1.0]
        if kind.nonnegative:
            bad += [-1e-3]
        if kind.above is not None:
            bad += [kind.above]
        if kind.below is not None:
            bad += [kind.below]
        return bad
    if isinstance(kind, Integer):
        return [1.5, kind.minimum - 1, "3", Raw(str(2**70))]
    if isinstance(kind, Boolean):
        return [1, "yes"]
    if isinstance(kind, Text):
        return [5, "", "x" * (kind.max_length + 1)]
    if isinstance(kind, Choice):
        return ["bogus", 3]
    if isinstance(kind, Vector):
        bad = [[1.0] * (kind.length - 1), ["a"] + [1.0] * (kind.length - 1), "5",
               [Raw("inf")] + [1.0] * (kind.length - 1)]
        if kind.positive:
            bad.append([0.0] + [1.0] * (kind.length - 1))
        return bad
    if isinstance(kind, ScalarOrVector):
        return [-1.0, [1.0] * (kind.length - 1), "x"]
    if isinstance(kind, Interval):
        return [[3.0, 1.0], [1.0], "a"]
    if isinstance(kind, Points):
        return [[[0, 0]], [], "x"]
    if isinstance(kind, Sign):
        return [0, 2]
    raise AssertionError(kind)


def _base_for(section: str, variant: str | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario, the table of ``section`` in it) with ``variant`` chosen."""
    data = copy.deepcopy(BASE)
    if section == "path":
        data["path"] = copy.deepcopy(PATHS[variant])
        return data, data["path"]
    if section == "disturbances.wind":
        data["disturbances"] = {"wind": [copy.deepcopy(WINDS[variant])]}
        return data, data["disturbances"]["wind"][0]
    if section == "faults":
        data["faults"] = [copy.deepcopy(FAULTS[variant])]
        return data, data["faults"][0]
    if not section:
        return data, data
    table = data.setdefault(section, {})
    if variant is not None:
        table["type"] = variant
    return data, table


def _schema_cases() -> list[tuple[str, dict[str, Any], str]]:
    """One case per (field, bad value) of the schema, each in a scenario that uses the field:
    the type key and the common fields with the first variant, each variant's own fields with
    that variant."""
    cases = []
    for sec in SCHEMA:
        groups: list[tuple[str | None, list]] = []
        first = next(iter(sec.variants), None)
        groups.append((first, ([sec.type_field()] if sec.variants else []) + list(sec.fields)))
        groups += [(name, list(v.fields)) for name, v in sec.variants.items()]
        prefix = f"{sec.name}[0]" if sec.array else sec.name
        for variant, fields in groups:
            for f in fields:
                for i, bad in enumerate(_bad_values(f.kind)):
                    data, table = _base_for(sec.name, variant)
                    table[f.key] = bad
                    field = f"{prefix}.{f.key}" if prefix else f.key
                    cases.append((f"{field}-{variant or ''}-{i}", data, field))
    return cases


def _set(path: str, value: Any, base: dict[str, Any] | None = None) -> dict[str, Any]:
    data = copy.deepcopy(BASE if base is None else base)
    *heads, last = path.split(".")
    node = data
    for h in heads:
        node = node.setdefault(h, {})
    node[last] = value
    return data


def _without(section: str, key: str | None = None) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    if key is None:
        del data[section]
    else:
        del data[section][key]
    return data


def _path(**kw: Any) -> dict[str, Any]:
    return _set("path", kw)


def _parametric(y: str, s_range: tuple[float, float] = (0.5, 20.0), **more: Any) -> dict[str, Any]:
    return _path(type="parametric", x="s", y=y, z="1", s_range=list(s_range), **more)


DEEP = "a = " + "[" * 5000 + "]" * 5000 + "\n"

STRUCTURE: list[tuple[str, str | dict[str, Any], str]] = [
    ("toml-syntax", "[path\ntype = 'circle'\n", "TOML syntax error"),
    ("toml-duplicate-key", "name = 'again'\n" + to_toml(BASE), "TOML syntax error"),
    ("toml-nested-5000", DEEP + to_toml(BASE), "nested too deeply"),
    ("toml-deep-tables", _set("path.yaw", {"a": {"b": {"c": {"d": 1}}}}), "path.yaw"),
    ("missing-path", _without("path"), "path"),
    ("missing-reference", _without("reference"), "reference"),
    ("missing-simulation", _without("simulation"), "simulation"),
    ("missing-initial", _without("initial"), "initial"),
    ("missing-speed", _without("reference", "speed"), "reference.speed"),
    ("missing-duration", _without("simulation", "duration"), "simulation.duration"),
    ("missing-offset-e1", _without("initial", "offset_e1"), "initial.offset_e1"),
    ("missing-offset-e2", _without("initial", "offset_e2"), "initial.offset_e2"),
    ("missing-path-type", _path(radius=1.5), "path.type"),
    ("missing-parametric-x", _path(type="parametric", y="s", z="1", s_range=[0, 1]), "path.x"),
    ("missing-spline-waypoints", _path(type="spline"), "path.waypoints"),
    ("missing-surface-start", _path(type="surface", surface1="z", surface2="x"), "path.start"),
    ("missing-wind-type", _set("disturbances.wind", [{"force": [1, 0, 0]}]),
     "disturbances.wind[0].type"),
    ("missing-step-start", _set("disturbances.wind", [{"type": "step", "force": [1, 0, 0]}]),
     "disturbances.wind[0].start"),
    ("path-not-a-table", _set("path", 3), "path"),
    ("reference-not-a-table", _set("reference", [1, 2]), "reference"),
    ("wind-not-tables", _set("disturbances.wind", 5), "disturbances.wind"),
    ("wind-entry-not-a-table", _set("disturbances.wind", [1]), "disturbances.wind[0]"),
    ("unknown-table", _set("simulaton", {"duration": 1}), "simulaton"),
    ("unknown-top-key", _set("nmae", "x"), "nmae"),
    ("unknown-path-key", _set("path.raduis", 1.5), "path.raduis"),
    ("other-variant-key", _set("path.waypoints", [[0, 0, 0], [1, 1, 1]]), "path.waypoints"),
    ("unknown-controller-key", _set("controller.gains", [1, 2, 3, 4]), "controller.gains"),
    ("observer-key-with-state", _set("controller", {"type": "state", "k": 40.0}), "controller.k"),
    ("unknown-wind-key", _set("disturbances.wind", [{"type": "constant", "force": [0, 0, 0],
                                                     "freq": 1}]), "disturbances.wind[0].freq"),
    ("unknown-objective-key", _set("objective.dist", 0.1), "objective.dist"),
    ("unknown-vehicle-key", _set("vehicle.mass", 0.1), "vehicle.mass"),
]

CROSS: list[tuple[str, dict[str, Any], str]] = [
    ("line-start-is-end", _path(type="line", start=[0, 0, 1], end=[0, 0, 1]), "path.end"),
    ("circle-zero-normal", _path(type="circle", normal=[0, 0, 0]), "path.normal"),
    ("closed-spline-two-points", _path(type="spline", waypoints=[[0, 0, 1], [1, 0, 1]],
                                       closed=True), "path.waypoints"),
    ("spline-coinciding-points", _path(type="spline", waypoints=[[0, 0, 1], [0, 0, 1],
                                                                  [1, 0, 1]]), "path.waypoints"),
    ("surface-range-without-start", _path(**PATHS["surface"], s_range=[0.5, 2.0]),
     "path.s_range"),
    ("yaw-limit-without-yaw", _set("path.yaw_offset_limit_deg", 30.0), "path.yaw_offset_limit_deg"),
    ("poles-and-gamma", _set("controller", {"poles": 2.0, "gamma": [1, 4, 6, 4]}),
     "controller.gamma"),
    ("gamma-not-hurwitz", _set("controller.gamma", [1.0, 1.0, 1.0, 1.0]), "controller.gamma"),
    ("fmax-without-limits", _set("vehicle", {"Fmax": 1.0, "rotor_limits": False}), "vehicle.Fmax"),
    ("fmax-below-hover", _set("vehicle.Fmax", 0.05), "vehicle.Fmax"),
    ("heavy-mismatch-below-hover", _set("disturbances.mass_mismatch", 0.99), "vehicle.Fmax"),
    ("dt-longer-than-duration", _set("simulation.dt", 2.0), "simulation.dt"),
    ("rate-not-multiple-of-dt", _set("controller.rate", 300.0), "controller.rate"),
    ("rate-1e9", _set("controller.rate", 1e9), "controller.rate"),
    ("continuous-observer", _set("simulation.mode", "continuous"), "simulation.mode"),
    ("noise-with-state", _set("disturbances", {"noise_position": 0.001},
                              _set("controller.type", "state")), "disturbances.noise_position"),
    ("yaw-noise-with-state", _set("disturbances", {"noise_yaw": 0.001},
                                  _set("controller.type", "state")), "disturbances.noise_yaw"),
    ("duration-below-one-sample", _set("simulation.duration", 0.001), "simulation.duration"),
    ("duration-1e7", _set("simulation.duration", 1e7), "simulation.duration"),
    ("dt-tiny", _set("simulation", {"duration": 1.0, "dt": 1e-7}, _set("controller.rate", 1e6)),
     "simulation."),
    ("transient-at-end", _set("objective.transient", 1.0), "objective.transient"),
    ("transient-after-end", _set("objective.transient", 5.0), "objective.transient"),
    ("wind-force-and-velocity", _set("disturbances.wind", [{"type": "constant", "force": [1, 0, 0],
                                                            "velocity": [1, 0, 0]}]),
     "disturbances.wind[0].force"),
    ("wind-neither", _set("disturbances.wind", [{"type": "constant"}]), "disturbances.wind[0]"),
    ("wind-velocity-without-drag", _set("disturbances.wind", [{"type": "constant",
                                                               "velocity": [1, 0, 0]}]),
     "disturbances.wind[0].drag"),
    ("wind-force-with-drag", _set("disturbances.wind", [{"type": "constant", "force": [1, 0, 0],
                                                         "drag": 0.1}]),
     "disturbances.wind[0].drag"),
    ("engine-c-with-state", _set("simulation.engine", "c", _set("controller.type", "state")),
     "simulation.engine"),
    ("faults-in-continuous-mode", _set("faults", [FAULTS["dropout"]], _set(
        "simulation", {"duration": 1.0, "mode": "continuous"}, _set("controller.type", "state"))),
     "simulation.mode"),
    ("faults-not-tables", _set("faults", 3), "faults"),
    ("fault-unknown-key", _set("faults", [{**FAULTS["restart"], "offset": [1, 0, 0]}]),
     "faults[0].offset"),
    ("gust-negative-std", _set("disturbances.wind", [{"type": "gust", "force": [-1, 0, 0]}]),
     "disturbances.wind[0].force"),
    # The start: every invalid start names initial.*
    ("start-at-circle-centre", _set("initial.offset_e1", 1.5), "initial.offset_e1"),
    ("start-beyond-centre", _set("initial.offset_e1", 2.5), "initial.offset_e1"),
    ("start-near-next-coil", _set("initial", {"offset_e1": 0.4, "offset_e2": 0.3},
                                  _path(type="helix", radius=1.5, pitch=0.5, turns=4)),
     "initial.offset_e1"),
    ("initial-s-outside-range", _set("initial.s", 50.0, _path(**PATHS["line"])), "initial.s"),
    ("initial-s-below-range", _set("initial.s", -1.0, _parametric("0.1*s")), "initial.s"),
    ("start-beyond-position-limit", _set("path.center", [2e4, 0, 1]), "initial.offset_e1"),
    ("open-path-too-short", _set("reference.speed", 10.0, _path(**PATHS["line"])),
     "simulation.duration"),
    ("speed-1e6-on-open-path", _set("reference.speed", 1e6, _parametric("0.1*s")),
     "simulation.duration"),
    # Curves that cannot be flown.
    ("expression-abs", _parametric("sqrt((s - 2)**2)"), "path.y"),
    ("expression-users-abs", _parametric("sqrt(s**2)", (-1.0, 20.0)), "path.y"),
    ("expression-pole", _parametric("1/(s - 1.2345)"), "path.y"),
    ("expression-double-pole", _parametric("1/(s - 3)**2"), "path.y"),
    ("expression-tan-pole", _parametric("tan(s)"), "path.y"),
    ("expression-log-domain", _parametric("log(s - 1)"), "path.y"),
    ("expression-sqrt-domain", _parametric("sqrt(s - 3)"), "path.y"),
    ("expression-asin-domain", _parametric("asin(s/10)"), "path.y"),
    ("expression-nested-18", _parametric("sin(" * 18 + "s" + ")" * 18), "path.y"),
    ("expression-nested-6", _parametric("sin(" * 6 + "s" + ")" * 6), "path.y"),
    ("expression-syntax", _parametric("sin(s"), "path.y"),
    ("expression-unknown-name", _parametric("q*s"), "path.y"),
    ("expression-unknown-function", _parametric("abs(s)"), "path.y"),
    ("expression-attribute", _parametric("s.real"), "path.y"),
    ("expression-power-caret", _parametric("s^2"), "path.y"),
    ("expression-huge-exponent", _parametric("s**1000"), "path.y"),
    ("expression-import", _parametric("__import__('os')"), "path.y"),
    ("expression-constant-curve", _path(type="parametric", x="1", y="2", z="1", s_range=[0, 1]),
     "path"),
    ("expression-vertical", _path(type="parametric", x="0.5*sin(s)", y="0", z="1 + s",
                                  s_range=[0, 3]), "path"),
    ("yaw-pole", _parametric("0.1*s", yaw="1/(s - 2)"), "path.yaw"),
    ("yaw-far-from-heading", _set("path.yaw", "0.5"), "path.yaw"),
    ("yaw-syntax", _set("path.yaw", "s +"), "path.yaw"),
]


def _all_cases() -> list[tuple[str, str | dict[str, Any], str]]:
    return _schema_cases() + STRUCTURE + CROSS


CASES = _all_cases()


def test_the_suite_is_large_and_the_base_scenario_is_valid(tmp_path, capsys):
    assert len(CASES) >= 140
    assert len({c[0] for c in CASES}) == len(CASES)
    f = tmp_path / "base.toml"
    f.write_text(to_toml(BASE))
    assert cli.main(["simulate", str(f), "--out", str(tmp_path / "o"), "--quiet", "--no-plots"]) == 0
    for name, extra in list(PATHS.items()):
        data = copy.deepcopy(BASE)
        data["path"] = extra
        data["initial"]["offset_e1"] = 0.05
        from quadpath.scenario import parse_scenario

        parse_scenario(to_toml(data))  # each base path parses
    for wind in WINDS.values():
        from quadpath.scenario import parse_scenario

        parse_scenario(to_toml(_set("disturbances.wind", [wind])))
    for fault in FAULTS.values():
        parse_scenario(to_toml(_set("faults", [fault])))


@pytest.mark.parametrize(("case", "data", "field"), CASES, ids=[c[0] for c in CASES])
def test_malformed_scenario_exits_2_naming_the_field(case, data, field, tmp_path, capsys):
    f = tmp_path / "scenario.toml"
    f.write_text(data if isinstance(data, str) else to_toml(data))
    out = tmp_path / "out"
    start = time.monotonic()
    status = cli.main(["simulate", str(f), "--out", str(out), "--quiet"])
    elapsed = time.monotonic() - start
    captured = capsys.readouterr()
    assert status == 2, captured.err
    lines = captured.err.strip("\n").split("\n")
    assert len(lines) == 1 and lines[0].startswith("quadpath: error: "), captured.err
    assert "Traceback" not in captured.err
    assert field in lines[0], lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]
    assert elapsed < 10.0 and math.isfinite(elapsed)
