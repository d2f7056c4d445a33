"""Monte Carlo robustness batch: the observer-based controller on the
built-in paths under random initial offsets, measurement noise, mass mismatch and wind, scored
against the paper's objective (5).

    python -m bench.monte_carlo                    # 200 flights, seed 2026, 2 processes
    python -m bench.monte_carlo --flights 20 --processes 1 --duration 4

Each flight starts from one of the example scenarios in scenarios/ (one per built-in path type,
``BASE_SCENARIOS``, taken in turn) with the controller, gains (``quadpath.control.tuning.default_gains``,
read when the flight is built), rate, vehicle, speed, duration and transient of that file, and
replaces its ``[initial]`` and ``[disturbances]`` by random draws (one ``numpy`` generator seeded
with ``seed`` draws every flight's parameters in the parent process, so the batch does not depend
on the number of processes):

* initial offset: magnitude uniform in [0, ``max_offset``] m, direction uniform in the (n1, n2)
  plane (offset_e1 = r cos a, offset_e2 = r sin a), at rest, yaw along the path;
* plant mass = (1 + mismatch) x model mass, mismatch uniform in [-``mass_mismatch``, +``mass_mismatch``]
  (inertia not perturbed);
* Gaussian measurement noise on x, y, z (``noise_position`` m) and yaw (``noise_yaw`` rad), a fresh
  seed per flight;
* wind: a horizontal step of speed uniform in [0, ``wind_max``] m/s, uniform direction, starting at a
  time uniform in ``wind_start`` s, acting through linear drag ``f = c (w - V)`` with
  ``c = DRAG_PER_KG x model mass`` (0.34 N s/m per kg: about 9 % of the weight at 2.5 m/s, the
  drag of scenarios/circle-disturbed.toml for the Crazyflie), plus a seeded random gust
  (Ornstein-Uhlenbeck, ``gust_std`` m/s per axis, 0.5 s correlation time) added to the wind through
  the same drag (given to the scenario as a force, c x gust velocity, so the -c V term is not
  counted twice).

A flight is scored by :func:`quadpath.results.metrics.summarize` over ``t >= transient`` for every set of
thresholds in ``thresholds`` (default: objective (5) as stated, dist <= 2 cm, |sigma' - V*| <= 2 % V*,
yaw error <= 1 degree, and a wider set for the disturbed case). A flight that raises counts as a
failure under every set and keeps its error message.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

BASE_SCENARIOS = ("circle", "default", "helix", "line", "figure-eight", "viviani", "spline",
                  "parametric", "surface")
"""Example scenarios (scenarios/<name>.toml) the flights start from: one per built-in path type
(circle, climbing helix with the Crazyflie, descending helix with the 1 kg vehicle, line, 3D
figure-eight, Viviani's curve, spline, expression curve with a designer yaw, surface intersection)."""

DRAG_PER_KG = 0.34
"""Linear drag coefficient per kg of model mass, N s/m/kg (see the module docstring)."""

STRICT = {"dist_max": 0.02, "speed_error_max": 0.02, "yaw_error_max_deg": 1.0}
"""Objective (5) as the issue states it: dist <= 2 cm, |sigma' - V*| <= 2 % of V*, yaw error <= 1 deg."""

WIDE = {"dist_max": 0.05, "speed_error_max": 0.05, "yaw_error_max_deg": 2.0}
"""Wider thresholds for the disturbed case, reported next to STRICT."""

DEFAULT_THRESHOLDS = {"objective (5)": STRICT, "wide": WIDE}


@dataclasses.dataclass(frozen=True)
class Config:
    """Distribution of the random flights (see the module docstring for the meaning)."""

    flights: int = 200
    seed: int = 2026
    scenarios: tuple[str, ...] = BASE_SCENARIOS
    max_offset: float = 0.5
    mass_mismatch: float = 0.2
    noise_position: float = 5e-4
    noise_yaw: float = 5e-4
    wind_max: float = 2.5
    wind_start: tuple[float, float] = (2.0, 6.0)
    gust_std: float = 0.3
    duration: float | None = None
    """Flight length override, s (None: each scenario's own); the transient becomes half of it."""

    def __post_init__(self) -> None:
        if not (isinstance(self.flights, int) and self.flights >= 1):
            raise ValueError(f"flights: expected an integer >= 1, got {self.flights!r}")
        if not isinstance(self.seed, int):
            raise ValueError(f"seed: expected an integer, got {self.seed!r}")
        if not self.scenarios:
            raise ValueError("scenarios: expected at least one scenario name")
        for name in ("max_offset", "mass_mismatch", "noise_position", "noise_yaw", "wind_max", "gust_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if self.mass_mismatch >= 1:
            raise ValueError(f"mass_mismatch: expected a fraction < 1, got {self.mass_mismatch!r}")
        a, b = self.wind_start
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a <= b):
            raise ValueError(f"wind_start: expected 0 <= start <= end, got {self.wind_start!r}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration: expected a positive time in s or None, got {self.duration!r}")


def _scenario_files() -> dict[str, Any]:
    from quadpath.scenario import example_scenario_paths

    return {p.stem: p for p in example_scenario_paths()}


def draw_flights(config: Config) -> list[dict[str, Any]]:
    """The random flight parameters, one plain dict per flight (picklable, JSON-ready)."""
    files = _scenario_files()
    missing = [n for n in config.scenarios if n not in files]
    if missing:
        raise ValueError(f"scenarios: no example scenario named {missing}; known: {sorted(files)}")
    rng = np.random.default_rng(config.seed)
    flights = []
    for i in range(config.flights):
        name = config.scenarios[i % len(config.scenarios)]
        r = config.max_offset * rng.uniform()
        a = rng.uniform(0.0, 2.0 * math.pi)
        wind_dir = rng.uniform(0.0, 2.0 * math.pi)
        flights.append({
            "index": i,
            "scenario": name,
            "file": str(files[name]),
            "offset_e1": r * math.cos(a),
            "offset_e2": r * math.sin(a),
            "offset": r,
            "mass_mismatch": rng.uniform(-config.mass_mismatch, config.mass_mismatch),
            "noise_position": config.noise_position,
            "noise_yaw": config.noise_yaw,
            "noise_seed": int(rng.integers(0, 2**31 - 1)),
            "wind_speed": config.wind_max * rng.uniform(),
            "wind_direction": wind_dir,
            "wind_start": rng.uniform(*config.wind_start),
            "gust_std": config.gust_std,
            "gust_seed": int(rng.integers(0, 2**31 - 1)),
            "duration": config.duration,
        })
    return flights


def build_scenario(flight: dict[str, Any]):
    """The :class:`quadpath.scenario.Scenario` of one drawn flight (its base file with the drawn
    ``[initial]`` and ``[disturbances]``; duration and transient overridden when given)."""
    from quadpath.flight.vehicle import preset
    from quadpath.scenario import WindSpec, load_scenario

    base = load_scenario(flight["file"])
    mass = base.vehicle.overrides.get("m", preset(base.vehicle.preset).m)
    drag = DRAG_PER_KG * mass
    w = flight["wind_speed"]
    c, s = math.cos(flight["wind_direction"]), math.sin(flight["wind_direction"])
    wind = [WindSpec(type="step", velocity=(w * c, w * s, 0.0), drag=drag, start=flight["wind_start"])]
    if flight["gust_std"] > 0:
        g = drag * flight["gust_std"]
        wind.append(WindSpec(type="gust", force=(g, g, g), time_constant=0.5, seed=flight["gust_seed"]))
    disturbances = dataclasses.replace(
        base.disturbances,
        wind=tuple(wind),
        mass_mismatch=flight["mass_mismatch"],
        noise_position=flight["noise_position"],
        noise_yaw=flight["noise_yaw"],
        seed=flight["noise_seed"],
    )
    initial = dataclasses.replace(base.initial, offset_e1=flight["offset_e1"], offset_e2=flight["offset_e2"])
    changes: dict[str, Any] = {"initial": initial, "disturbances": disturbances}
    if flight.get("duration") is not None:
        d = float(flight["duration"])
        changes["simulation"] = dataclasses.replace(base.simulation, duration=d)
        changes["objective"] = dataclasses.replace(base.objective, transient=0.5 * d)
    return dataclasses.replace(base, **changes)


def run_flight(flight: dict[str, Any], thresholds: dict[str, dict[str, float]] | None = None) -> dict[str, Any]:
    """Fly one drawn flight and score it under every set of ``thresholds`` (name -> dist_max,
    speed_error_max, yaw_error_max_deg). Returns the flight's parameters plus ``scores`` (name ->
    met, max_dist, max_speed_error (fraction of V*), max_yaw_error_deg), ``wall_s`` and ``error``
    (None, or the message of the exception that stopped the flight: then every score is unmet)."""
    from quadpath.results import metrics
    from quadpath.scenario import run_scenario

    thresholds = DEFAULT_THRESHOLDS if thresholds is None else thresholds
    record = dict(flight)
    record["error"] = None
    start = time.perf_counter()
    try:
        scenario = build_scenario(flight)
        result = run_scenario(scenario).result
        speed = scenario.reference.speed
        scores = {}
        for name, th in thresholds.items():
            summary = metrics.summarize(result, transient=scenario.objective.transient, **th)
            scores[name] = {
                "met": bool(summary["objective_5_met"]),
                "max_dist": summary["max_dist_after_transient"],
                "max_speed_error": summary["max_speed_error_after_transient"] / speed,
                "max_yaw_error_deg": math.degrees(summary["max_yaw_error_after_transient"]),
            }
        record["transient"] = scenario.objective.transient
        record["flight_duration"] = scenario.simulation.duration
    except Exception as exc:  # noqa: BLE001 - a failed flight is a result of the batch, not a crash
        record["error"] = f"{type(exc).__name__}: {exc}"
        nan = float("nan")
        scores = {name: {"met": False, "max_dist": nan, "max_speed_error": nan, "max_yaw_error_deg": nan}
                  for name in thresholds}
    record["scores"] = scores
    record["wall_s"] = time.perf_counter() - start
    return record


def _run_one(args: tuple[dict[str, Any], dict[str, dict[str, float]]]) -> dict[str, Any]:
    return run_flight(*args)


def run_batch(
    flights: Sequence[dict[str, Any]],
    thresholds: dict[str, dict[str, float]] | None = None,
    processes: int = 2,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Fly ``flights`` over ``processes`` worker processes (1: in this process) with a tqdm
    progress bar; returns the records of :func:`run_flight` in flight order."""
    from tqdm import tqdm

    if not (isinstance(processes, int) and processes >= 1):
        raise ValueError(f"processes: expected an integer >= 1, got {processes!r}")
    thresholds = DEFAULT_THRESHOLDS if thresholds is None else thresholds
    bar = tqdm(total=len(flights), unit="flight", desc="Monte Carlo", disable=not progress)
    records: list[dict[str, Any]] = []
    try:
        if processes == 1:
            for f in flights:
                records.append(run_flight(f, thresholds))
                bar.update(1)
        else:
            ctx = multiprocessing.get_context("fork")
            with ProcessPoolExecutor(max_workers=processes, mp_context=ctx) as pool:
                futures = [pool.submit(_run_one, (f, thresholds)) for f in flights]
                for fut in as_completed(futures):
                    records.append(fut.result())
                    bar.update(1)
    finally:
        bar.close()
    return sorted(records, key=lambda r: r["index"])


def success_counts(records: Iterable[dict[str, Any]], group: Callable[[dict], str] | None = None
                   ) -> dict[str, dict[str, tuple[int, int]]]:
    """Successes per threshold set: ``{threshold name: {group: (successes, flights)}}``, with
    the group ``"all"`` always present (``group(record)`` names further groups, e.g. the path)."""
    out: dict[str, dict[str, list[int]]] = {}
    for rec in records:
        keys = ["all"] + ([group(rec)] if group is not None else [])
        for name, score in rec["scores"].items():
            table = out.setdefault(name, {})
            for k in keys:
                cell = table.setdefault(k, [0, 0])
                cell[0] += int(bool(score["met"]))
                cell[1] += 1
    return {name: {k: (v[0], v[1]) for k, v in table.items()} for name, table in out.items()}


CRITERIA = (("dist", "max_dist", "dist_max"), ("speed", "max_speed_error", "speed_error_max"),
            ("yaw", "max_yaw_error_deg", "yaw_error_max_deg"))
"""(criterion, score field, threshold key) of objective (5)."""


def criterion_failures(records: Iterable[dict[str, Any]], name: str, thresholds: dict[str, float]
                       ) -> dict[str, int]:
    """How many flights break each criterion of the threshold set ``name`` (``dist``, ``speed``,
    ``yaw``: the maximum after the transient above its threshold; one flight can break several)
    and how many raised (``error``)."""
    out = {"dist": 0, "speed": 0, "yaw": 0, "error": 0}
    for rec in records:
        if rec["error"] is not None:
            out["error"] += 1
            continue
        score = rec["scores"][name]
        for crit, key, th in CRITERIA:
            v = score[key]
            if not (math.isfinite(v) and v <= thresholds[th]):
                out[crit] += 1
    return out


def percentile(records: Sequence[dict[str, Any]], score: str, key: str, q: float) -> float:
    """The q-th percentile of one score field over the flights that completed."""
    values = [r["scores"][score][key] for r in records if r["error"] is None]
    values = [v for v in values if math.isfinite(v)]
    return float(np.percentile(values, q)) if values else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=Config.flights)
    ap.add_argument("--seed", type=int, default=Config.seed)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None, help="override every flight's length, s")
    ap.add_argument("--gust-std", type=float, default=Config.gust_std, help="random gust, m/s per axis (0: none)")
    args = ap.parse_args(argv)
    config = Config(flights=args.flights, seed=args.seed, duration=args.duration, gust_std=args.gust_std)
    records = run_batch(draw_flights(config), processes=args.processes)
    counts = success_counts(records, group=lambda r: r["scenario"])
    for name, table in counts.items():
        ok, n = table["all"]
        print(f"{name} {DEFAULT_THRESHOLDS[name]}: {ok}/{n} flights ({100.0 * ok / n:.1f} %)")
        for k, (ok_k, n_k) in table.items():
            if k != "all":
                print(f"  {k}: {ok_k}/{n_k}")
    errors = [r for r in records if r["error"]]
    if errors:
        print(f"{len(errors)} flights raised, e.g. #{errors[0]['index']}: {errors[0]['error']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
