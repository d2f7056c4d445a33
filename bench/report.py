"""Benchmark report: every figure of `make bench`, each with the command that produced
it, written to docs/benchmarks.md.

    python -m bench.report                     # `make bench`: all sections, writes docs/benchmarks.md
    python -m bench.report --only simulation   # one section, printed (not written)
    python -m bench.report --flights 20 --out out/benchmarks.md

Sections (``SECTIONS``):

* ``derive``: ``make derive`` time (derivation + code generation into a clean temporary folder),
  CasADi instruction counts of the generated functions against the automatic-differentiation
  baseline recorded in generated/manifest.json, ``quadpath.normal_form`` call time single and
  batched; all from the functions of bench/bench_derive.py.
* ``simulation``: bench/bench_simulation.py's own figures (run as subprocesses: the Python law and
  the C law in the Python loop), bench/bench_python_engine.py's arithmetic floor, and the ratio to
  RotorPy measured here in one process, back to back: quadpath's ``simulate`` with the
  observer-based controller against ``rotorpy.simulate.simulate`` with RotorPy's ``SE3Control``,
  the same path, flight length and control rate.
* ``embedded``: instructions per controller step, host callgrind (double) and Cortex-M4 under QEMU
  with ``-icount`` (float), from ``make -C embedded callgrind`` and ``make -C embedded run`` built
  in a temporary folder (``BUILD=...``), or "not measured: toolchain missing".
* ``monte-carlo``: the Monte Carlo campaign scenarios/campaigns/monte-carlo.toml flown through
  ``quadpath.campaign`` (success of objective (5) and the wide thresholds per base scenario, read from
  its flights.parquet), and its first ``--ablation-flights`` flown again without the random gust.

Nothing is hard-coded: gains come from ``quadpath.control.tuning.default_gains()`` when the flights are
built, counts from the manifest, times and instruction counts from the runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "docs" / "benchmarks.md"
def _interpreter() -> str:
    exe = Path(sys.executable)
    try:
        return str(exe.relative_to(ROOT))
    except ValueError:
        return str(exe)


PY = _interpreter()
"""How the commands in the report spell the interpreter: the one running this script (relative to
the repository when it lives there, e.g. .venv/bin/python under `make bench`)."""

SECTIONS = ("derive", "simulation", "embedded", "monte-carlo")


@dataclass
class Figure:
    """One measured figure: what, its value (text, units included) and the command that produced it."""

    name: str
    value: str
    command: str


@dataclass
class Section:
    """A titled block of the report: a figure table and free text (markdown lines) after it."""

    title: str
    figures: list[Figure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _cmd(*parts: str) -> str:
    return " ".join(parts)


# ------------------------------------------------------------------------------------ derive
def read_manifest(timeout: float = 120.0) -> dict[str, Any]:
    """generated/manifest.json; waits up to ``timeout`` s while it is missing or half written
    (another `make derive --clean` running in the same checkout)."""
    import json

    path = ROOT / "generated" / "manifest.json"
    deadline = time.monotonic() + timeout
    while True:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            if time.monotonic() > deadline:
                raise
            time.sleep(1.0)


def derive_section() -> Section:
    """Figures of bench/bench_derive.py (derive time, instruction counts, call times)."""
    from bench import bench_derive as bd
    cmd = _cmd(PY, "-m bench.bench_derive")
    sec = Section("Derivation, generated code, normal_form calls")
    seconds = bd.derive_seconds()
    sec.figures.append(Figure("`make derive` (SymPy derivation + CasADi code generation, clean output folder)",
                              f"{seconds:.2f} s wall", cmd))
    manifest = read_manifest()
    counts = {f["name"]: f["n_instructions"] for f in manifest["functions"]}
    for name, baseline in manifest.get("ad_baseline_n_instructions", {}).items():
        sec.figures.append(Figure(
            f"`{name}` CasADi instructions: generated vs automatic differentiation (jtimes + cse)",
            f"{counts[name]} vs {baseline} (ratio {counts[name] / baseline:.2f})", cmd))
    for name in ("nominal_b", "deviations"):
        if name in counts:
            sec.figures.append(Figure(f"`{name}` CasADi instructions", str(counts[name]), cmd))
    single, batch = bd.call_times()
    sec.figures.append(Figure("`quadpath.normal_form`, one state per call (validated)",
                              f"{single * 1e6:.1f} us per call", cmd))
    sec.figures.append(Figure("`quadpath.normal_form_batch`, 10000 states in one call",
                              f"{batch * 1e6:.2f} us per state", cmd))
    sec.notes.append("Instruction counts are `n_instructions` of generated/manifest.json (the AD baseline is "
                     "recorded there by `make derive`); the times are wall clock on this machine.")
    return sec


# -------------------------------------------------------------------------------- simulation
def _quadpath_flight(path, speed: float, rate: float, duration: float):
    from quadpath.control import ObserverController
    from quadpath.control.tuning import default_gains
    from quadpath.flight.vehicle import crazyflie
    from quadpath.simulate import initial_state, simulate

    dt = 1.0 / rate
    ctrl = ObserverController(path, crazyflie(), default_gains(), speed, dt)
    x0 = initial_state(path, 0.4, 0.3)

    def run() -> Any:
        return simulate(path, ctrl, duration, x0, dt=min(0.001, dt))

    return run


def _rotorpy_flight(path, speed: float, rate: float, duration: float):
    import numpy as np
    from quadpath.adapters import rotorpy as adapter
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World

    qp = adapter.crazyflie_params()
    dt = 1.0 / rate

    def run() -> Any:
        # Fresh objects per run, set up as rotorpy.environments.Environment does by default.
        traj = adapter.ArcLengthTrajectory(path, speed)
        f0 = traj.update(0.0)
        state0 = adapter.hover_state(f0["x"], f0["yaw"], qp)
        vehicle = Multirotor(qp, initial_state=state0, control_abstraction="cmd_motor_speeds", aero=True)
        imu = Imu(p_BS=np.zeros(3), R_BS=np.eye(3), sampling_rate=rate)
        mocap = MotionCapture(sampling_rate=rate, with_artifacts=False)
        world = World.empty((-10.0, 10.0, -10.0, 10.0, -10.0, 10.0))
        out = simulate(world, state0, vehicle, SE3Control(qp), traj, NoWind(), imu, mocap, NullEstimator(),
                       duration, dt, 0.25, False, terminate=False)
        return out

    return run


def _timed(run: Callable[[], Any]) -> tuple[float, float, Any]:
    w, c = time.perf_counter(), time.process_time()
    out = run()
    return time.perf_counter() - w, time.process_time() - c, out


def speed_ratio(duration: float = 20.0, rate: float = 500.0, repeat: int = 3, speed: float = 1.0) -> dict[str, Any]:
    """Wall and CPU time of a ``duration`` s flight on the circle R = 1.5 m at ``speed`` m/s, the
    controller at ``rate`` Hz: quadpath (observer controller, RK4 plant at <= 1 ms) and RotorPy
    (SE3Control, its Multirotor with RK45 over each control period), alternated ``repeat`` times
    in this process after a short warm-up of each. Returns the medians and the ratio."""
    if not (isinstance(repeat, int) and repeat >= 1):
        raise ValueError(f"repeat: expected an integer >= 1, got {repeat!r}")
    for name, v in (("duration", duration), ("rate", rate), ("speed", speed)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: expected a positive number, got {v!r}")
    from quadpath.paths import Circle

    path = Circle(1.5, (0.0, 0.0, 1.0))
    qp_run = _quadpath_flight(path, speed, rate, duration)
    rp_run = _rotorpy_flight(path, speed, rate, duration)
    _quadpath_flight(path, speed, rate, min(0.5, duration))()  # warm-up (translation of generated functions)
    _rotorpy_flight(path, speed, rate, min(0.5, duration))()
    qp_wall, qp_cpu, rp_wall, rp_cpu = [], [], [], []
    rp_samples = 0
    for _ in range(repeat):
        w, c, _result = _timed(qp_run)
        qp_wall.append(w)
        qp_cpu.append(c)
        w, c, out = _timed(rp_run)
        rp_wall.append(w)
        rp_cpu.append(c)
        rp_samples = len(out[0])
    qw, rw = statistics.median(qp_wall), statistics.median(rp_wall)
    qc, rc = statistics.median(qp_cpu), statistics.median(rp_cpu)
    return {
        "duration": duration, "rate": rate, "repeat": repeat, "speed": speed,
        "quadpath_wall": qw, "quadpath_cpu": qc, "rotorpy_wall": rw, "rotorpy_cpu": rc,
        "rotorpy_samples": rp_samples, "ratio_wall": rw / qw, "ratio_cpu": rc / qc,
        "quadpath_walls": qp_wall, "rotorpy_walls": rp_wall,
    }


def simulation_section(duration: float = 20.0, rate: float = 500.0, repeat: int = 3,
                       run_bench_simulation: bool = True) -> Section:
    """bench/bench_simulation.py's figures (the Python law, the C law in the Python loop), the Python
    engine's arithmetic floor (bench/bench_python_engine.py --floor) and the quadpath / RotorPy ratio
    (:func:`speed_ratio`)."""
    sec = Section("Closed-loop simulation speed")
    if run_bench_simulation:
        sim = ["-m", "bench.bench_simulation", "--repeat", str(repeat), "--duration", f"{duration:g}",
               "--rate", f"{rate:g}"]
        runs = [
            ("quadpath `simulate`, observer controller (bench/bench_simulation.py, figure-eight, median)", sim, 1),
            (('the same loop (Python plant, `engine = "python"`) with the C controller (CController, C jets of '
              "the curve)"), [*sim, "--controller", "c"], 1),
            (("the Python engine's arithmetic floor (bytecodes per sample; the cheapest float operation and math "
              "call times their counts)"), ["-m", "bench.bench_python_engine", "--floor"], 2),
        ]
        for what, args, last in runs:
            proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, check=False)
            lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
            value = " ".join(lines[-last:]) if proc.returncode == 0 and lines else f"failed (exit code {proc.returncode})"
            sec.figures.append(Figure(what, value, _cmd(PY, *args)))
    cmd = _cmd(PY, "-m bench.report --only simulation"
               + (f" --sim-duration {duration:g} --sim-rate {rate:g} --sim-repeat {repeat}"
                  if (duration, rate, repeat) != (20.0, 500.0, 3) else ""))
    try:
        r = speed_ratio(duration, rate, repeat)
    except ImportError as exc:
        sec.figures.append(Figure("RotorPy comparison", f"not measured: {exc}", cmd))
        return sec
    rt_q = r["duration"] / r["quadpath_wall"]
    rt_r = r["duration"] / r["rotorpy_wall"]
    sec.figures.append(Figure(
        f"quadpath `simulate`: observer controller at {rate:g} Hz, RK4 plant at 1 ms, {duration:g} s on the circle",
        f"{r['quadpath_wall']:.3f} s wall ({rt_q:.1f}x real time), {r['quadpath_cpu']:.3f} s CPU", cmd))
    sec.figures.append(Figure(
        f"RotorPy `simulate()`: SE3Control at {rate:g} Hz (t_step {1e3 / rate:g} ms), {duration:g} s on the circle",
        f"{r['rotorpy_wall']:.3f} s wall ({rt_r:.1f}x real time), {r['rotorpy_cpu']:.3f} s CPU", cmd))
    sec.figures.append(Figure("ratio RotorPy / quadpath (same run, back to back, medians)",
                              f"{r['ratio_wall']:.1f}x wall, {r['ratio_cpu']:.1f}x CPU", cmd))
    sec.notes += [
        (f"Both flights: circle R = 1.5 m at 1 m altitude, V* = {r['speed']:g} m/s, {duration:g} s, controller at "
        f"{rate:g} Hz, Crazyflie; medians of {repeat} alternating runs in one process after a 0.5 s warm-up "
        f"of each (individual walls: quadpath {', '.join(f'{v:.2f}' for v in r['quadpath_walls'])} s; "
        f"RotorPy {', '.join(f'{v:.2f}' for v in r['rotorpy_walls'])} s)."),
        ("quadpath: `quadpath.simulate.simulate` with `ObserverController(path, crazyflie(), default_gains(), "
        "V*, 1/rate)` from a 0.5 m offset (the bench_simulation start), plant eqs. 4, 8 by RK4 at 1 ms, "
        "whole call including the post-processing of the recorded states."),
        ("RotorPy 3.0.0: `rotorpy.simulate.simulate(world, state0, Multirotor(crazyflie_params, "
        "control_abstraction='cmd_motor_speeds', aero=True), SE3Control, ArcLengthTrajectory, NoWind, Imu, "
        "MotionCapture, NullEstimator, t_final, 1/rate, 0.25, False, terminate=False)`, set up like "
        "`rotorpy.environments.Environment`'s defaults (its IMU and motion-capture models run every step); "
        f"starts on the path at hover; {r['rotorpy_samples']} samples recorded. Its plant is richer "
        "(rotor lag, drag, full rigid body; scipy RK45 per step), so the ratio compares whole simulators, "
        "not equal models."),
    ]
    return sec


# ---------------------------------------------------------------------------------- embedded
EMBEDDED_TOOLS = {"callgrind": ("cc", "valgrind"),
                  "check": ("cc", "arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")}


def _make_embedded(target: str, build: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "-C", "embedded", target, f"PYTHON={sys.executable}", f"BUILD={build}"],
                          cwd=ROOT, capture_output=True, text=True, check=False)


def read_figures(build: str | Path, name: str) -> dict[str, Any] | None:
    """``BUILD/<name>.json`` written by the embedded targets (embedded/Makefile), or None."""
    import json

    try:
        return json.loads((Path(build) / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def embedded_figures(build: str | Path) -> list[tuple[str, str | None, str]]:
    """(label, value or None when missing, target) of every figure the embedded targets wrote."""
    out: list[tuple[str, str | None, str]] = []
    cg = read_figures(build, "callgrind")
    out.append(("host instructions per `qp_step`, double (valgrind callgrind)",
                f"{cg['per_step']} per step ({cg['total']:,} in {cg['steps']:,} steps, first one with the global "
                "search)" if cg else None, "callgrind"))
    m4 = read_figures(build, "m4_run")
    value = None
    if m4 and "instructions_per_step" in m4:
        ins, stack = m4["instructions_per_step"], m4["stack_bytes"]
        value = (f"{ins['mean']} mean, {ins['max']} max per step; {ins['first_sample']} on the first sample (global "
                 f"search); {ins['steps']:,} steps; stack {stack['regular_sample']} B (first sample "
                 f"{stack['first_sample']} B); " + ("embedded check passed" if m4["passed"] else "EMBEDDED CHECK FAILED"))
    out.append(("Cortex-M4 instructions per `qp_step`, float (QEMU mps2-an386, -icount shift=0)", value, "check"))
    sizes = read_figures(build, "sizes")
    out.append(("bytes linked into the M4 image (after --gc-sections): controller, spline, generated model, curve",
                (", ".join(f"{name.removesuffix('.o')} {v['text']} text + {v['rodata']} rodata"
                           for name, v in sizes["objects"].items())
                 + f"; total {sizes['total']['text']} text + {sizes['total']['rodata']} rodata") if sizes else None,
                "check"))
    fc = read_figures(build, "float_check")
    out.append(("double-precision helpers or math in the float image (arm-none-eabi-nm)",
                ("none" if fc["passed"] else "FOUND: " + " ".join(fc["double_symbols"])) if fc else None, "check"))
    return out


def _harness_gains(build: str | Path) -> str:
    """The gains the embedded flight was compiled with (``BUILD/flight_gains.json``)."""
    g = read_figures(build, "flight_gains")
    if g is None:
        return "unknown"
    return f"k = {g['k']:g}, N = ({', '.join(f'{v:g}' for v in g['N'])}), from flight_gains.json"


def embedded_section() -> Section:
    """Host callgrind (double) and M4 QEMU icount (float) instructions per ``qp_step``, the M4 image's
    sizes and its double-precision check, read from the JSON the embedded targets write."""
    from quadpath.control.tuning import default_gains

    sec = Section("C controller step")
    build = tempfile.mkdtemp(prefix="quadpath-bench-embedded-")
    try:
        results: dict[str, subprocess.CompletedProcess | str] = {}
        for target, tools in EMBEDDED_TOOLS.items():
            missing = [t for t in tools if shutil.which(t) is None]
            results[target] = (f"not measured: toolchain missing ({', '.join(missing)})" if missing
                               else _make_embedded(target, build))
        for label, value, target in embedded_figures(build):
            cmd = f"make -C embedded {target} PYTHON={PY} BUILD=<temporary folder>"
            result = results[target]
            if isinstance(result, str):
                value = result
            elif value is None:
                tail = " / ".join((result.stdout + result.stderr).strip().splitlines()[-2:])
                value = f"not measured: `{cmd}` failed (exit code {result.returncode}): {tail}"
            sec.figures.append(Figure(label, value, cmd))
        harness = _harness_gains(build)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    g = default_gains()
    sec.notes.append(
        "All figures come from the closed-loop test flight of embedded/ (embedded/flight_helix.toml; see "
        "embedded/README.md), built in a temporary folder (`BUILD=...` on the make command line) whose JSON "
        f"files they are read from, with the gains compiled into the harness ({harness}); the Python default "
        f"gains at the time of this report are k = {g.k:g}, N = ({', '.join(f'{v:g}' for v in g.N)}). The "
        "instruction count per step does not depend on the gain values.")
    return sec


# ------------------------------------------------------------------------------- monte carlo
MC_CAMPAIGN = ROOT / "scenarios" / "campaigns" / "monte-carlo.toml"
"""The Monte Carlo campaign the section flies (quadpath.campaign)."""

CRITERIA = ("dist", "speed", "yaw")
"""The criteria of objective (5), as the ``*_broken`` columns of the campaign name them."""


def mc_campaign(flights: int | None = None, seed: int | None = None, duration: float | None = None,
                engine: str | None = None, gust: bool = True) -> Any:
    """The campaign of :data:`MC_CAMPAIGN` with the report's overrides: number of flights, seed,
    every flight's duration (the transient becomes half of it), ``simulation.engine``; ``gust=False``
    drops the random gust from the wind (the draws stay those of the file: flight i keeps its
    offset, mass, noise and step wind)."""
    from quadpath.campaign import load_campaign

    if flights is not None and not (isinstance(flights, int) and flights >= 1):
        raise ValueError(f"flights: expected an integer >= 1, got {flights!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: expected a positive time in s, got {duration!r}")
    campaign = load_campaign(MC_CAMPAIGN)
    changes: dict[str, Any] = {k: v for k, v in (("flights", flights), ("seed", seed), ("engine", engine))
                               if v is not None}
    sets = dict(campaign.set)
    if duration is not None:
        sets |= {"simulation.duration": float(duration), "objective.transient": 0.5 * float(duration)}
    if not gust:
        sets["disturbances.wind"] = [w for w in sets["disturbances.wind"] if w.get("type") != "gust"]
    return dataclasses.replace(campaign, set=sets, **changes)


def fly_campaign(campaign: Any, workers: int = 2, progress: bool = True) -> tuple[list[dict[str, Any]], float]:
    """Fly ``campaign`` with ``quadpath.campaign.run_campaign`` (a LocalCluster of ``workers``) into a
    temporary folder; returns its Parquet rows in flight order, each with the flight's ``speed`` (V*,
    m/s) added, and the wall time of the run (s)."""
    from quadpath.campaign import run_campaign, store
    from quadpath.campaign.draws import plan_flights

    speeds = {p.flight: p.scenario.reference.speed for p in plan_flights(campaign)}
    with tempfile.TemporaryDirectory(prefix="quadpath-bench-mc-") as out:
        start = time.perf_counter()
        run_campaign(campaign, out, workers=workers, progress=progress, report=False)
        wall = time.perf_counter() - start
        rows = store.read_rows(out).to_pylist()
    return [dict(r, speed=speeds[r["flight"]]) for r in rows], wall


def _mc_args(flights: int, seed: int | None, duration: float | None, engine: str | None, workers: int,
             gust: bool = True) -> list[str]:
    """Arguments of ``bench.report --only monte-carlo`` that reproduce a run."""
    args = ["--flights", str(flights)] + ([] if gust else ["--no-gust", "--ablation-flights", "0"])
    if seed is not None:
        args += ["--seed", str(seed)]
    if duration is not None:
        args += ["--duration", f"{duration:g}"]
    if engine is not None:
        args += ["--engine", engine]
    return args + ["--workers", str(workers)]


def broken_counts(rows: Sequence[dict[str, Any]], column: str) -> dict[str, int]:
    """Flights breaking each criterion (``dist``, ``speed``, ``yaw``; one flight can break several)
    by the campaign column ``column`` (``objective_5_broken``, ``wide_broken``), and ``error``: the
    flights that raised."""
    out = dict.fromkeys((*CRITERIA, "error"), 0)
    for r in rows:
        if r["error"] is not None:
            out["error"] += 1
            continue
        for crit in filter(None, (r[column] or "").split("+")):
            out[crit] += 1
    return out


def _worst(values: Sequence[float | None], scale: float = 1.0) -> str:
    vals = [v * scale for v in values if v is not None and math.isfinite(v)]
    return f"{max(vals):.3g}" if vals else "-"


def _thresholds_text(campaign: Any) -> str:
    """The objective (5) thresholds of the base scenarios (one text when they agree)."""
    from quadpath.campaign.draws import plan_flights

    texts = {}
    for p in plan_flights(campaign, range(min(len(campaign.bases), campaign.total_flights))):
        o = p.scenario.objective
        texts.setdefault(f"dist <= {100 * o.dist_max:g} cm, |sigma' - V*| <= {100 * o.speed_error_max:g} % V*, "
                         f"yaw error <= {o.yaw_error_max_deg:g} deg", []).append(p.base)
    if len(texts) == 1:
        return next(iter(texts))
    return "; ".join(f"{', '.join(bases)}: {text}" for text, bases in texts.items())


def monte_carlo_section(flights: int = 200, seed: int | None = None, duration: float | None = None,
                        engine: str | None = None, workers: int = 2, progress: bool = True,
                        ablation_flights: int = 54, gust: bool = True) -> tuple[Section, list[dict[str, Any]]]:
    """Fly the Monte Carlo campaign (:func:`mc_campaign`, :func:`fly_campaign`) and tabulate its
    Parquet rows: success of objective (5) (each base scenario's ``[objective]``) and of the
    campaign's wide thresholds, divergences, the criteria the misses break, per base scenario;
    then, when ``ablation_flights`` > 0, the first ``ablation_flights`` flights again without the
    random gust, to show what the gust alone costs (``gust=False``: every flight without it, no
    ablation). Returns the section and the rows."""
    from quadpath.control.tuning import default_gains

    campaign = mc_campaign(flights, seed, duration, engine, gust)
    rows, wall = fly_campaign(campaign, workers, progress)
    cmd = _cmd(PY, "-m bench.report --only monte-carlo", *_mc_args(flights, seed, duration, engine, workers, gust))
    names = ["objective_5", *campaign.thresholds]
    labels = {"objective_5": "objective (5)", **{n: n for n in campaign.thresholds}}
    limits = {"objective_5": _thresholds_text(campaign)} | {
        n: f"dist <= {100 * th['dist_max']:g} cm, |sigma' - V*| <= {100 * th['speed_error_max']:g} % V*, "
           f"yaw error <= {th['yaw_error_max_deg']:g} deg" for n, th in campaign.thresholds.items()}
    sec = Section(f"Monte Carlo: {len(rows)} flights, observer-based controller, built-in paths")
    n = len(rows)
    for name in names:
        ok = sum(bool(r[f"{name}_met"]) for r in rows)
        sec.figures.append(Figure(f"success rate, {labels[name]}: {limits[name]} after the transient",
                                  f"{ok}/{n} = {100.0 * ok / n:.1f} %", cmd))
    diverged = sum(bool(r["diverged"]) for r in rows)
    errors = [r for r in rows if r["error"] is not None]
    sec.figures.append(Figure("flights that diverged / raised", f"{diverged} / {len(errors)}", cmd))
    for name in names:
        f = broken_counts(rows, f"{name}_broken")
        sec.figures.append(Figure(
            f"flights breaking each criterion of {labels[name]} (one flight can break several)",
            f"dist {f['dist']}, speed {f['speed']}, yaw {f['yaw']}; raised {f['error']}", cmd))
    if ablation_flights > 0 and gust:
        calm_flights = min(ablation_flights, flights)
        calm_rows, _ = fly_campaign(mc_campaign(calm_flights, seed, duration, engine, gust=False), workers, progress)
        calm_cmd = _cmd(PY, "-m bench.report --only monte-carlo",
                        *_mc_args(calm_flights, seed, duration, engine, workers, gust=False))
        for name in names:
            ok = sum(bool(r[f"{name}_met"]) for r in calm_rows)
            ok_g = sum(bool(r[f"{name}_met"]) for r in rows[:calm_flights])
            f = broken_counts(calm_rows, f"{name}_broken")
            sec.figures.append(Figure(
                f"the same first {calm_flights} flights without the random gust, {labels[name]}",
                f"{ok}/{calm_flights} = {100.0 * ok / calm_flights:.1f} % (with the gust: {ok_g}/{calm_flights}); "
                f"breaking dist {f['dist']}, speed {f['speed']}, yaw {f['yaw']}; raised {f['error']}", calm_cmd))
    g = default_gains()
    sec.notes.append(
        f"The campaign {MC_CAMPAIGN.relative_to(ROOT)} (`quadpath campaign`, seed {campaign.seed}: flight i draws from "
        f"numpy default_rng([seed, i])), {campaign.flights} flights, engine "
        f"{campaign.engine or 'of each base scenario'}, flown on a LocalCluster of {workers} workers in {wall:.0f} s "
        "wall (validation, cluster start, flights, Parquet rows); every figure is read from its flights.parquet. "
        f"Gains: `quadpath.control.tuning.default_gains()` read at run time: gamma = "
        f"({', '.join(f'{v:g}' for v in g.gamma)}), a = ({', '.join(f'{v:g}' for v in g.a)}), k = {g.k:g}, "
        f"N = ({', '.join(f'{v:g}' for v in g.N)}).")
    draws = "; ".join(f"`{d.key}` {d.kind} {list(d.args)}" for d in campaign.draws)
    sec.notes.append(
        f"Per flight, drawn (`[campaign.draw]`): {draws}; set from them (`[campaign.set]`, the file's header says what "
        f"they mean): {', '.join(f'`{k}`' for k in campaign.set)}"
        + ("" if gust else " (the random gust left out: --no-gust)")
        + ". Controller, gains, rate, vehicle, speed, duration and transient: those of each base scenario file"
        + (f" (duration overridden to {duration:g} s, transient half of it)." if duration else "."))
    sec.notes += ["", "| base scenario | flights | " + " | ".join(f"{labels[n]} met" for n in names)
                  + " | diverged | median / worst max dist after transient (m) | worst speed error (% V*) | "
                  "worst yaw error (deg) | misses of objective (5) by the criteria they break |",
                  "|---|---|" + "---|" * len(names) + "---|---|---|---|---|"]
    for base in dict.fromkeys(r["base"] for r in rows):
        recs = [r for r in rows if r["base"] == base]
        done = [r for r in recs if r["error"] is None]
        dists = [r["max_dist_after_transient"] for r in done if r["max_dist_after_transient"] is not None]
        med = f"{statistics.median(dists):.3g}" if dists else "-"
        cells = [f"{sum(bool(r[f'{n}_met']) for r in recs)}/{len(recs)}" for n in names]
        speed = [None if r["max_speed_error_after_transient"] is None else r["max_speed_error_after_transient"] / r["speed"]
                 for r in done]
        misses: dict[str, int] = {}
        for r in recs:
            if not r["objective_5_met"]:
                key = "raised" if r["error"] is not None else (r["objective_5_broken"] or "?")
                misses[key] = misses.get(key, 0) + 1
        sec.notes.append(
            f"| {base} | {len(recs)} | " + " | ".join(cells) + f" | {sum(bool(r['diverged']) for r in recs)} | "
            f"{med} / {_worst(dists)} | {_worst(speed, 100.0)} | "
            f"{_worst([r['max_yaw_error_after_transient'] for r in done], 180.0 / math.pi)} | "
            + (", ".join(f"{k} {v}" for k, v in sorted(misses.items(), key=lambda kv: -kv[1])) or "-") + " |")

    def violation(r: dict[str, Any]) -> float:
        """Largest ratio of a maximum after the transient to its threshold in the base's objective
        (a miss has one above 1; a missing maximum, e.g. of a non-finite flight, counts as infinite)."""
        o = r["objective"]
        values = (r["max_dist_after_transient"], r["max_speed_error_after_transient"], r["max_yaw_error_after_transient"])
        limits = (o.dist_max, o.speed_error_max * r["speed"], math.radians(o.yaw_error_max_deg))
        return max(math.inf if v is None else v / lim for v, lim in zip(values, limits, strict=True))

    failed = [r for r in rows if not r["objective_5_met"] and r["error"] is None]
    if failed:
        from quadpath.campaign.draws import plan_flights

        objectives = {p.flight: p.scenario.objective for p in plan_flights(campaign, [r["flight"] for r in failed])}
        failed = [dict(r, objective=objectives[r["flight"]]) for r in failed]
        sec.notes += ["", (f"The {min(8, len(failed))} worst of the {len(failed)} completed flights that miss objective "
                      "(5) (largest ratio of a maximum after the transient to its threshold):"), "",
                      ("| # | base scenario | offset (m) | mass mismatch | step wind (m/s) at (s) | max dist (m) | "
                      "max speed error (% V*) | max yaw error (deg) | diverged | broken |"),
                      "|---|---|---|---|---|---|---|---|---|---|"]
        for r in sorted(failed, key=violation, reverse=True)[:8]:
            sec.notes.append(
                f"| {r['flight']} | {r['base']} | {r['offset']:.2f} | {r['disturbances.mass_mismatch']:+.3f} | "
                f"{r['wind_speed']:.2f} at {r['wind_start']:.1f} | {_worst([r['max_dist_after_transient']])} | "
                f"{_worst([r['max_speed_error_after_transient']], 100.0 / r['speed'])} | "
                f"{_worst([r['max_yaw_error_after_transient']], 180.0 / math.pi)} | "
                f"{'yes' if r['diverged'] else 'no'} | {(r['objective_5_broken'] or '').replace('+', ', ')} |")
    if errors:
        sec.notes += ["", (f"{len(errors)} flights raised (counted as failures), e.g. #{errors[0]['flight']} "
                      f"({errors[0]['base']}): {errors[0]['error']}")]
    return sec, rows


# -------------------------------------------------------------------------------- the report
def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(sections: Sequence[Section], command: str, elapsed: float | None = None) -> str:
    """The markdown report: a header naming the command and the machine, then each section."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    lines = [
        "# Benchmarks",
        "",
        f"Written by `{command}` (`make bench`); do not edit by hand: run it again. "
        f"Machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        + (f"; the whole report took {elapsed:.0f} s." if elapsed is not None else "."),
        ("Wall times depend on the load of the machine (other processes on the cores); CPU times are given "
        "where they matter."),
    ]
    for sec in sections:
        lines += ["", f"## {sec.title}", ""]
        if sec.figures:
            lines += ["| figure | value | command |", "|---|---|---|"]
            lines += [f"| {_cell(f.name)} | {_cell(f.value)} | `{_cell(f.command)}` |" for f in sec.figures]
        if sec.notes:
            lines += [""] + sec.notes
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=SECTIONS, action="append",
                    help="run only this section (repeatable); prints the markdown instead of writing --out")
    ap.add_argument("--out", type=Path, default=None, help=f"output file (default {DEFAULT_OUT.relative_to(ROOT)})")
    ap.add_argument("--flights", type=int, default=200, help="Monte Carlo flights (campaign.flights)")
    ap.add_argument("--seed", type=int, default=None, help="Monte Carlo seed (default: the campaign file's)")
    ap.add_argument("--workers", type=int, default=2, help="Monte Carlo LocalCluster workers")
    ap.add_argument("--duration", type=float, default=None, help="Monte Carlo flight length override, s")
    ap.add_argument("--engine", choices=("python", "c"), default=None,
                    help="Monte Carlo simulation.engine (default: each base scenario's)")
    ap.add_argument("--no-gust", action="store_true", help="Monte Carlo flights without the random gust")
    ap.add_argument("--ablation-flights", type=int, default=54,
                    help="fly this many of the Monte Carlo draws again without the gust (0: skip)")
    ap.add_argument("--sim-duration", type=float, default=20.0)
    ap.add_argument("--sim-rate", type=float, default=500.0)
    ap.add_argument("--sim-repeat", type=int, default=3)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    wanted = args.only or list(SECTIONS)
    start = time.perf_counter()
    sections: list[Section] = []
    for name in SECTIONS:
        if name not in wanted:
            continue
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        if name == "derive":
            sections.append(derive_section())
        elif name == "simulation":
            sections.append(simulation_section(args.sim_duration, args.sim_rate, args.sim_repeat))
        elif name == "embedded":
            sections.append(embedded_section())
        else:
            sec, _ = monte_carlo_section(args.flights, args.seed, args.duration, args.engine, workers=args.workers,
                                         progress=not args.no_progress, ablation_flights=args.ablation_flights,
                                         gust=not args.no_gust)
            sections.append(sec)
    given = sys.argv[1:] if argv is None else list(argv)
    command = f"{PY} -m bench.report" + (" " + shlex.join(given) if given else "")
    text = render(sections, command, time.perf_counter() - start)
    if args.only and args.out is None:
        print(text)
        return 0
    out = DEFAULT_OUT if args.out is None else args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
