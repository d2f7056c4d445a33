"""From a campaign to its flights: the drawn inputs of every flight, seeded by index, and the
validated :class:`quadpath.scenario.Scenario` each one flies.

Flight ``k`` is draw ``i = k // G`` at grid point ``g = k % G`` (G grid points, in the order of
``itertools.product`` over ``[campaign.grid]``); it flies base ``i mod len(base)``. Draw ``i``
takes its values from ``numpy.random.default_rng([seed, i])``, one value per ``[campaign.draw]``
entry in file order, so a flight's inputs depend on its index only (never on the number of
workers or the order in which flights finish) and every grid point sees the same draws.

``[campaign.set]`` values are constants or ``{expr = "..."}`` (a string, or a list of strings for
a vector, anywhere inside the value): expressions in the bare draw and grid names and
``model_mass`` (the base scenario's vehicle model mass, kg), parsed by
:func:`quadpath.paths.expression.parse_expression` (no eval); an expression that is just a name
passes the value on unchanged (an integer stays an integer, e.g. a seed).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from quadpath.campaign.spec import Campaign, CampaignError, Draw
from quadpath.scenario import Scenario, ScenarioError, build_vehicles, parse_scenario
from quadpath.scenario.overrides import apply_overrides


@dataclass(frozen=True)
class PlannedFlight:
    """One flight of a campaign: its index, base name, drawn and grid inputs (column -> value)
    and the validated scenario it flies."""

    flight: int
    base: str
    inputs: dict[str, Any]
    scenario: Scenario


def _draw(rng: np.random.Generator, d: Draw) -> Any:
    if d.kind == "uniform":
        return float(rng.uniform(*d.args))
    if d.kind == "normal":
        return float(rng.normal(*d.args))
    if d.kind == "integers":
        return int(rng.integers(d.args[0], d.args[1], endpoint=True))
    return d.args[int(rng.integers(len(d.args)))]


def draw_values(campaign: Campaign, index: int) -> dict[str, Any]:
    """The ``[campaign.draw]`` values of draw ``index`` (key -> value, file order)."""
    rng = np.random.default_rng([campaign.seed, index])
    return {d.key: _draw(rng, d) for d in campaign.draws}


def grid_points(campaign: Campaign) -> list[dict[str, Any]]:
    """Every point of ``[campaign.grid]`` (key -> value), ``itertools.product`` order."""
    keys = [k for k, _ in campaign.grid]
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*(v for _, v in campaign.grid))]


def _compile_set(campaign: Campaign, names: list[str]) -> Callable[[dict[str, float]], dict[str, Any]]:
    """``[campaign.set]`` as a function of the variables (expressions compiled once)."""
    import sympy as sp
    from quadpath.paths.expression import parse_expression

    symbols = [sp.Symbol(n, real=True) for n in names]

    def compile_node(node: Any, where: str) -> Callable[[dict[str, float]], Any]:
        if isinstance(node, dict) and set(node) == {"expr"}:
            texts = node["expr"]
            single = isinstance(texts, str)
            items = [texts] if single else texts
            if not (isinstance(items, list) and items and all(isinstance(t, str) for t in items)):
                raise CampaignError(f"{campaign.source}: {where}: expr: expected a string or a list of strings")
            funcs = []
            for t in items:
                if t.strip() in names:  # a plain reference keeps the variable's type (an integer seed)
                    position = names.index(t.strip())
                    funcs.append(lambda *args, i=position: args[i])
                    continue
                try:
                    expr = parse_expression(t, f"{campaign.source}: {where}", names)
                except ValueError as exc:
                    raise CampaignError(str(exc)) from None
                funcs.append(sp.lambdify(symbols, expr, modules="math"))

            def evaluate(env: dict[str, float]) -> Any:
                args = [env[n] for n in names]
                try:
                    values = [v if isinstance(v, int) else float(v) for v in (f(*args) for f in funcs)]
                except (ValueError, ZeroDivisionError, OverflowError) as exc:
                    raise CampaignError(f"{campaign.source}: {where}: cannot evaluate at {env}: {exc}") from None
                return values[0] if single else values

            return evaluate
        if isinstance(node, dict):
            parts = {k: compile_node(v, f"{where}.{k}") for k, v in node.items()}
            return lambda env: {k: f(env) for k, f in parts.items()}
        if isinstance(node, list):
            parts_list = [compile_node(v, f"{where}[{i}]") for i, v in enumerate(node)]
            return lambda env: [f(env) for f in parts_list]
        return lambda env: node

    compiled = {k: compile_node(v, f'campaign.set."{k}"') for k, v in campaign.set.items()}
    return lambda env: {k: f(env) for k, f in compiled.items()}


def _origin(campaign: Campaign, field: str) -> str | None:
    """The campaign table and key that set the scenario ``field`` (None: the base itself)."""
    tables = [("campaign.draw", [d.key for d in campaign.draws]), ("campaign.grid", [k for k, _ in campaign.grid]),
              ("campaign.set", list(campaign.set))]
    if campaign.engine is not None:
        tables.append(("campaign", ["simulation.engine"]))
    for table, keys in tables:
        for key in keys:
            if field == key or field.startswith((key + ".", key + "[")) or key.startswith(field + "."):
                return "campaign.engine" if table == "campaign" else f'{table}."{key}"'
    return None


def _model_mass(campaign: Campaign, base) -> float:
    try:
        return float(build_vehicles(parse_scenario(base.data, source=str(base.file)))[0].m)
    except ScenarioError as exc:
        raise CampaignError(f"{campaign.source}: campaign.base: {exc}") from None


def plan_flights(campaign: Campaign, flights: Iterable[int] | None = None) -> list[PlannedFlight]:
    """The flights (all, or the indices ``flights``), each validated as a scenario before any
    flies. Raises :class:`CampaignError` naming the campaign key behind a bad scenario field."""
    variables = [d.key for d in campaign.draws if "." not in d.key] + [k for k, _ in campaign.grid if "." not in k]
    set_values = _compile_set(campaign, [*variables, "model_mass"])
    masses = {b.name: _model_mass(campaign, b) for b in campaign.bases}
    points = grid_points(campaign)
    indices = range(campaign.total_flights) if flights is None else flights
    planned = []
    draws: dict[int, dict[str, Any]] = {}
    for k in indices:
        i, g = divmod(k, len(points))
        if i not in draws:
            draws[i] = draw_values(campaign, i)
        base = campaign.bases[i % len(campaign.bases)]
        inputs = {**draws[i], **points[g]}
        env = {n: inputs[n] for n in variables} | {"model_mass": masses[base.name]}
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in env.values()):
            raise CampaignError(f"{campaign.source}: campaign.set: expression variables must be numbers, got {env}")
        overrides = {key: v for key, v in inputs.items() if "." in key} | set_values(env)
        if campaign.engine is not None:
            overrides["simulation.engine"] = campaign.engine
        marker = f"{base.file}"
        try:
            scenario = parse_scenario(apply_overrides(base.data, overrides), source=marker)
        except ScenarioError as exc:
            message = str(exc).removeprefix(marker + ": ")
            field = message.split(": ", 1)[0].split(", ")[0]
            origin = _origin(campaign, field)
            where = origin if origin is not None else f"campaign.base {base.name!r}"
            raise CampaignError(f"{campaign.source}: {where}: flight {k} (base {base.name}): {message}") from None
        planned.append(PlannedFlight(flight=k, base=base.name, inputs=inputs, scenario=scenario))
    return planned
