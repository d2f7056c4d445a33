"""The ``quadpath`` command line.

    quadpath simulate [SCENARIO] [--set SECTION.KEY=VALUE ...] [--out DIR] [--check]
                      [--no-plots] [--plot-format png|pdf|svg] [--record-rate HZ]
                      [--timeseries csv|parquet] [--quiet]
    quadpath scenarios                 the built-in scenarios with their descriptions
    quadpath schema                    every scenario key, its kind, unit and default
    quadpath codegen-curve SCENARIO --out DIR
    quadpath codegen-gains SCENARIO --out DIR
    quadpath campaign CAMPAIGN.toml --out DIR [--workers N] [--scheduler ADDRESS] [--quiet]
    quadpath --version

SCENARIO is a TOML file or the name of a built-in scenario (``quadpath scenarios``); without it
``simulate`` flies ``default``. ``--set`` overrides one key, validated like the file
(:mod:`quadpath.scenario.overrides`). ``simulate`` writes, into ``out/<scenario name>/`` unless
``--out`` says otherwise (the folder is written in a fresh temporary folder and moved into
place, so it never mixes two runs and is never half-written):

- ``timeseries.csv`` (or ``.parquet``): columns :data:`quadpath.scenario.TIMESERIES_COLUMNS`
  and the rest of the flight's columns, SI units (docs/outputs.md);
- ``summary.json``: objective (5) metrics with units, thresholds, gains, seeds, the quadpath
  version and the scenario's hash; ``scenario.toml`` (the file flown) and ``scenario.json`` (the
  data flown, overrides applied);
- figures ``path_3d``, ``deviations``, ``speed_attitude``, ``rotor_forces`` and, with wind or
  noise, ``disturbances``.

``codegen-curve`` emits the C jet function of the scenario's curve
(:func:`quadpath.derive.curve_printer.emit_curve`); ``codegen-gains`` writes ``DIR/qp_config.h``: the
scenario controller's params, gains and observer tables for ``qp_init``
(:func:`quadpath.control.c_config.emit_config`). ``campaign`` flies a campaign file
(:mod:`quadpath.campaign`).

Exit status: 0 done; 1 the flight could not complete; 2 bad input (one line on stderr,
``quadpath: error: <file>: <field>: <what was expected>``, nothing written); 3 with ``--check``
when objective (5) is not met. A flight that diverged (left the tube of the path or ended more
than 1 m from it) is reported on stderr and in ``summary.json`` (``diverged``).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib
import importlib.util
import json
import math
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path as FilePath
from typing import Any, NoReturn

import numpy as np
from quadpath import __version__
from quadpath.scenario import (
    TIMESERIES_COLUMNS,
    ScenarioError,
    build_path,
    builtin_names,
    example_scenario_paths,
    format_schema,
    load_scenario,
    parse_scenario,
    resolve_scenario,
)
from quadpath.scenario.overrides import apply_overrides, parse_assignments
from quadpath.scenario.reader import read_toml
from quadpath.scenario.run import fly, prepare

__all__ = ["format_summary", "main", "write_summary", "write_timeseries"]

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_OBJECTIVE_NOT_MET = 3
BUILD_SECONDS = 6
"""Longest CPU time the scenario's path may take to build (an expression too complex to
differentiate is refused instead of hanging)."""
_PATH_MODULES = ("quadpath.paths.base", "quadpath.paths.builtin", "quadpath.paths.spline",
                 "quadpath.paths.expression",
                 "quadpath.paths.surface", "quadpath.scenario.smoothness")
PLOT_FORMATS = ("png", "pdf", "svg")
OUTPUT_FILES = ("timeseries.csv", "timeseries.parquet", "summary.json", "scenario.toml",
                "scenario.json")
"""Files of an output folder besides the figures; a folder holding anything else is not
replaced."""


class _UsageError(Exception):
    """Bad command-line usage (reported in one line, exit status 2)."""


class _RunError(Exception):
    """The simulation could not complete (reported in one line, exit status 1)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors in one line instead of usage + message."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="quadpath",
        description="Coordinated path-following control of quadcopters (Kim, Pyrkin, Borisov).",
    )
    parser.add_argument("--version", action="version", version=f"quadpath {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sim = sub.add_parser(
        "simulate",
        help="fly a scenario and write the time series, summary and figures",
        description="Fly a scenario (a TOML file or a built-in name) and write timeseries, "
        "summary.json and figures into one output folder.",
    )
    sim.add_argument("scenario", nargs="?",
                     help="scenario TOML file or built-in name (default: default)")
    sim.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="SECTION.KEY=VALUE",
                     help="override one scenario key (repeatable), e.g. --set reference.speed=0.5")
    sim.add_argument("--out", help="output folder (default: out/<scenario name>)")
    sim.add_argument("--check", action="store_true",
                     help="exit with status 3 when objective (5) is not met")
    sim.add_argument("--no-plots", action="store_true", help="write no figures")
    sim.add_argument("--plot-format", choices=PLOT_FORMATS, default="png",
                     help="figure format (default png, 200 dpi)")
    sim.add_argument("--record-rate", type=float, metavar="HZ",
                     help="rows per second written to the time series (a divisor of "
                     "controller.rate; default: every controller sample)")
    sim.add_argument("--timeseries", choices=("csv", "parquet"), default="csv",
                     help="time-series format (parquet needs pyarrow: pip install "
                     "'quadpath[parquet]')")
    sim.add_argument("--quiet", action="store_true", help="no progress bar, no printed summary")
    sub.add_parser("scenarios", help="list the built-in scenarios",
                   description="List the built-in scenarios with their descriptions.")
    sub.add_parser("schema", help="print the scenario schema",
                   description="Print every scenario key with its kind, unit and default.")
    cg = sub.add_parser(
        "codegen-curve",
        help="emit the C jet function of a scenario's curve",
        description="Emit the C jet function of the scenario's curve (quadpath.derive.curve_printer).",
    )
    cg.add_argument("scenario", help="scenario TOML file or built-in name")
    cg.add_argument("--out", required=True, help="output directory for the C sources")
    gains = sub.add_parser(
        "codegen-gains",
        help="emit a C header of the scenario controller's params, gains and observer tables",
        description="Write DIR/qp_config.h for qp_init (quadpath.control.c_config.emit_config).",
    )
    gains.add_argument("scenario", help="scenario TOML file")
    gains.add_argument("--out", required=True, help="output directory for the header")
    cp = sub.add_parser(
        "campaign",
        help="fly a campaign of drawn and swept scenarios on Dask -> flights.parquet, report.md",
        description="Fly a campaign file (quadpath.campaign) on Dask; a rerun resumes.",
    )
    cp.add_argument("campaign", help="campaign TOML file (e.g. scenarios/campaigns/monte-carlo.toml)")
    cp.add_argument("--out", required=True, help="output directory (flights.parquet, report.md, plots/)")
    cp.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    cp.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
    cp.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


# ---------------------------------------------------------------------------------------------
# Output files.
# ---------------------------------------------------------------------------------------------


def write_timeseries(ts: Mapping[str, np.ndarray], file: str | FilePath, every: int = 1
                     ) -> FilePath:
    """Write every ``every``-th row of the time series: CSV through
    :func:`quadpath.results.timeseries.write_timeseries` (columns :data:`TIMESERIES_COLUMNS`
    first, full double precision), or Parquet (pyarrow) for a ``.parquet`` name."""
    from quadpath.results import timeseries

    rows = {name: np.asarray(values)[::every] for name, values in ts.items()}
    file = FilePath(file)
    if file.suffix != ".parquet":
        return timeseries.write_timeseries(rows, file, TIMESERIES_COLUMNS)
    import pyarrow as pa
    import pyarrow.parquet as pq

    missing = [c for c in TIMESERIES_COLUMNS if c not in rows]
    if missing:
        raise ValueError(f"timeseries: missing column(s) {', '.join(missing)}")
    names = list(TIMESERIES_COLUMNS) + [c for c in rows if c not in TIMESERIES_COLUMNS]
    pq.write_table(pa.table({c: np.asarray(rows[c], dtype=float) for c in names}), file)
    return file


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_summary(summary: Mapping[str, Any], file: str | FilePath) -> FilePath:
    """Write the summary as JSON (non-finite numbers, e.g. a settling time never reached,
    become null)."""
    file = FilePath(file)
    file.write_text(json.dumps(_json_safe(dict(summary)), indent=2) + "\n", encoding="utf-8")
    return file


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as aligned ``key: value`` lines for the terminal (tables of units, gains
    and seeds left to summary.json)."""
    shown = {k: v for k, v in summary.items() if k not in ("units", "gains", "seeds")}
    width = max(len(k) for k in shown)
    lines = []
    for key, value in shown.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{k}={_fmt(v)}" for k, v in value.items())
            lines.append(f"{key:<{width}}  {inner}")
        elif isinstance(value, bool):  # the outcome to worry about in capitals
            text = "yes" if value else "no"
            lines.append(f"{key:<{width}}  {text.upper() if value is _BAD_WHEN.get(key) else text}")
        else:
            lines.append(f"{key:<{width}}  {_fmt(value)}")
    return "\n".join(lines)


_BAD_WHEN = {"objective_5_met": False, "diverged": True}


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


# ---------------------------------------------------------------------------------------------
# The output folder: checked before flying, written aside, moved into place.
# ---------------------------------------------------------------------------------------------


def _ours(entry: FilePath) -> bool:
    stem_ok = entry.suffix.lstrip(".") in PLOT_FORMATS
    return entry.is_file() and (entry.name in OUTPUT_FILES or stem_ok)


def _check_out(out: FilePath) -> FilePath:
    """The output folder, refused (exit 2) when it cannot be (re)written safely."""
    if not str(out).strip():
        raise _UsageError("--out: expected a folder name, got ''")
    target = out.resolve()
    here = FilePath.cwd().resolve()
    if target == here or target in here.parents:
        raise _UsageError(f"--out {out}: is the current folder or one above it; name a new folder")
    if target.exists():
        if not target.is_dir():
            raise _UsageError(f"--out {out}: exists and is not a folder")
        foreign = [e.name for e in target.iterdir() if not _ours(e)]
        if foreign:
            raise _UsageError(f"--out {out}: holds {foreign[0]!r}, which quadpath did not write; "
                              "name another folder")
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise _UsageError(f"--out {out}: cannot create it ({parent} is not a writable folder)")
    return target


@contextlib.contextmanager
def _fresh_folder(target: FilePath) -> Iterator[FilePath]:
    """A temporary folder beside ``target``; on success it replaces ``target`` (never half
    written: a failure leaves ``target`` as it was)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = FilePath(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)
    try:
        yield tmp
        old = None
        if target.exists():
            old = FilePath(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
            target.rename(old / "previous")
        tmp.rename(target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


class _Expired(Exception):
    """The deadline of :func:`_deadline` passed (not a ValueError: nothing on the way catches it)."""


@contextlib.contextmanager
def _deadline(seconds: float, what: str) -> Iterator[None]:
    """Raise ScenarioError(what) once the block has used ``seconds`` of CPU time (a profiling
    timer, so a loaded machine does not count against it). Main thread only; elsewhere the block
    runs unguarded."""
    import threading

    if not hasattr(signal, "SIGPROF") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expired(signum: int, frame: Any) -> NoReturn:
        raise _Expired

    previous = signal.signal(signal.SIGPROF, expired)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        yield
    except _Expired:
        raise ScenarioError(what) from None
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, previous)


# ---------------------------------------------------------------------------------------------
# Commands.
# ---------------------------------------------------------------------------------------------


def _load(name_or_file: str | None, assignments: Sequence[str]):
    """(scenario, file, text, data flown) for a file or built-in name with ``--set`` applied."""
    file = resolve_scenario(name_or_file or "default")
    overrides = parse_assignments(assignments)
    if not overrides:
        scenario = load_scenario(file)
        text = file.read_text(encoding="utf-8")
        return scenario, file, text, read_toml(text, str(file))
    text = file.read_text(encoding="utf-8")
    data = apply_overrides(read_toml(text, str(file)), overrides)
    return parse_scenario(data, source=f"{file} (with --set)"), file, text, data


def _record_every(rate_hz: float | None, scenario) -> int:
    if rate_hz is None:
        return 1
    sim = scenario.simulation
    sample_rate = scenario.controller.rate if sim.mode == "sampled" else 1.0 / sim.dt
    every = round(sample_rate / rate_hz) if math.isfinite(rate_hz) and rate_hz > 0 else 0
    if every < 1 or abs(every * rate_hz - sample_rate) > 1e-9 * sample_rate:
        raise _UsageError(f"--record-rate: expected {sample_rate:g} Hz divided by a whole number, "
                          f"got {rate_hz:g}")
    return every


def _simulate(args: argparse.Namespace) -> int:
    scenario, file, text, data = _load(args.scenario, args.overrides)
    every = _record_every(args.record_rate, scenario)
    if args.timeseries == "parquet" and importlib.util.find_spec("pyarrow") is None:
        raise _UsageError("--timeseries parquet: needs pyarrow (pip install 'quadpath[parquet]')")
    target = _check_out(FilePath(args.out) if args.out is not None
                        else FilePath("out") / scenario.name)
    for module in _PATH_MODULES:  # imports (SymPy ...) take no part of the build's deadline
        importlib.import_module(module)

    with _deadline(BUILD_SECONDS, f"{scenario.source}: path: the curve took more than "
                   f"{BUILD_SECONDS} s of CPU time to build (expressions too large to differentiate five "
                   "times); simplify it"):
        path = build_path(scenario.path, scenario.source)
    prepared = prepare(scenario, path)
    try:
        flight = fly(prepared, progress=not args.quiet)
    except ValueError as exc:  # the flight itself failed (e.g. left the tube in continuous mode)
        raise _RunError(f"{file}: simulation failed: {str(exc).splitlines()[0]}") from None
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    summary = {
        **flight.summary,
        "quadpath_version": __version__,
        "scenario_file": str(file),
        "scenario_sha256": hashlib.sha256(canonical.encode()).hexdigest(),
        "overrides": list(args.overrides),
    }
    with _fresh_folder(target) as tmp:
        write_timeseries(flight.timeseries, tmp / f"timeseries.{args.timeseries}", every)
        write_summary(summary, tmp / "summary.json")
        (tmp / "scenario.toml").write_text(text, encoding="utf-8")
        (tmp / "scenario.json").write_text(json.dumps(data, indent=2, default=str) + "\n",
                                           encoding="utf-8")
        if not args.no_plots:
            from quadpath.results.plots import write_plots

            write_plots(flight, tmp, fmt=args.plot_format)
    if flight.summary["diverged"]:
        print(f"quadpath: warning: {scenario.name}: the flight diverged "
              f"({flight.summary['diverged_reason']})", file=sys.stderr)
    if not args.quiet:
        meta = flight.result.meta
        print(f"scenario {scenario.name} ({file})")
        print(format_summary(summary))
        wall = meta.get("wall_time_s")
        if wall:
            sim_s = scenario.simulation.duration
            print(f"simulated {sim_s:g} s in {wall:.2f} s wall ({sim_s / wall:.1f}x real time)")
        print(f"wrote {target}{os.sep}")
    if args.check and not flight.summary["objective_5_met"]:
        return EXIT_OBJECTIVE_NOT_MET
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    files = example_scenario_paths()
    width = max(len(f.stem) for f in files)
    for f, name in zip(files, builtin_names()):
        print(f"{name:<{width}}  {load_scenario(f).description}")
    return 0


def _schema(args: argparse.Namespace) -> int:
    sys.stdout.write(format_schema())
    return 0


def _codegen_curve(args: argparse.Namespace) -> int:
    scenario, *_ = _load(args.scenario, ())
    try:
        module = importlib.import_module("quadpath.derive.curve_printer")
    except ModuleNotFoundError as exc:
        if exc.name != "quadpath.derive.curve_printer":
            raise
        print(
            "quadpath: error: codegen-curve: quadpath.derive.curve_printer is not installed",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILED
    from quadpath.flight.engine.jets import c_jet_path  # built-in curves: their SymPy form

    path = c_jet_path(build_path(scenario.path, scenario.source))
    out = FilePath(args.out)
    if not str(args.out).strip() or (out.exists() and not out.is_dir()):
        raise _UsageError(f"--out {args.out}: expected a folder")
    out.mkdir(parents=True, exist_ok=True)
    try:
        written = module.emit_curve(path, out)
    except ValueError as exc:
        message = str(exc).splitlines()[0]
        if not message.startswith("path"):
            message = f"path: {message}"
        raise ScenarioError(f"{scenario.source}: {message}") from None
    if written:
        for f in written if isinstance(written, (list, tuple)) else [written]:
            print(f"wrote {f}")
    return 0


def _codegen_gains(args: argparse.Namespace) -> int:
    from quadpath.control.c_config import emit_config
    from quadpath.scenario.build import build_controller, build_vehicles

    scenario = load_scenario(args.scenario)
    path = build_path(scenario.path, scenario.source)
    controller = build_controller(scenario, path, build_vehicles(scenario)[0])
    try:
        written = emit_config(controller, args.out, f"quadpath codegen-gains {FilePath(args.scenario).name}")
    except ValueError as exc:
        raise ScenarioError(f"{scenario.source}: {str(exc).splitlines()[0]}") from None
    print(f"wrote {written}")
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from quadpath.campaign import load_campaign, run_campaign

    run_campaign(load_campaign(args.campaign), args.out, workers=args.workers,
                 scheduler=args.scheduler, progress=not args.quiet)
    print(f"wrote {FilePath(args.out) / 'flights.parquet'} and {FilePath(args.out) / 'report.md'}")
    return 0


_COMMANDS = {"simulate": _simulate, "scenarios": _scenarios, "schema": _schema,
             "codegen-curve": _codegen_curve, "codegen-gains": _codegen_gains, "campaign": _campaign}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadpath`` console script; returns the exit status."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            raise _UsageError(f"expected a command: {', '.join(_COMMANDS)} (see quadpath -h)")
        return _COMMANDS[args.command](args)
    except (_UsageError, ScenarioError) as exc:
        message = " ".join(str(exc).split("\n")[0].split())
        print(f"quadpath: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _RunError as exc:
        print(f"quadpath: error: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except KeyboardInterrupt:
        print("quadpath: interrupted", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError, OverflowError) as exc:
        print(f"quadpath: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
