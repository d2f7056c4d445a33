"""The ``quadpath`` command line.

    quadpath simulate [SCENARIO] [--out DIR] [--no-plots] [--quiet]
    quadpath codegen-curve SCENARIO --out DIR
    quadpath codegen-gains SCENARIO --out DIR
    quadpath campaign CAMPAIGN.toml --out DIR [--workers N] [--scheduler ADDRESS] [--quiet]

``simulate`` flies a scenario file (default: the shipped ``scenarios/default.toml``, the
observer-based controller on the 3D figure-eight from a 0.5 m offset) and writes

- ``DIR/timeseries.csv``: one row per controller sample, columns :data:`TIMESERIES_COLUMNS`
  (SI units, angles in rad);
- ``DIR/summary.json``: the metrics of objective (5) with the thresholds used
  (:data:`quadpath.scenario.SUMMARY_KEYS`);
- ``DIR/path_3d.png``, ``deviations.png``, ``speed_attitude.png``, ``rotor_forces.png``;
- ``DIR/scenario.toml``: a copy of the scenario flown;

and prints the summary. ``codegen-curve`` emits the C jet function of the scenario's curve
(:func:`quadpath.derive.curve_printer.emit_curve`); ``codegen-gains`` writes ``DIR/qp_config.h``: the
scenario controller's params, gains and observer tables for ``qp_init``
(:func:`quadpath.control.c_config.emit_config`). ``campaign`` flies a campaign file
(:mod:`quadpath.campaign`).

Bad input (missing file, TOML syntax error, invalid field, bad flag) exits with status 2 and a
single line on stderr: ``quadpath: error: <file>: <field>: <what was expected>``. A flight that
cannot complete (e.g. the vehicle leaves the tube of the path in continuous mode) exits with
status 1 and one line.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path as FilePath
from typing import Any, NoReturn

import numpy as np
from quadpath.scenario import (
    TIMESERIES_COLUMNS,
    ScenarioError,
    build_path,
    default_scenario_path,
    load_scenario,
    run_scenario,
)

__all__ = ["format_summary", "main", "write_summary", "write_timeseries"]

EXIT_BAD_INPUT = 2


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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sim = sub.add_parser(
        "simulate",
        help="fly a scenario and write timeseries.csv, summary.json and plots",
        description="Fly a scenario file and write timeseries.csv, summary.json and PNG plots.",
    )
    sim.add_argument(
        "scenario",
        nargs="?",
        help="scenario TOML file (default: the shipped scenarios/default.toml)",
    )
    sim.add_argument("--out", default="out", help="output directory (default: ./out)")
    sim.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sim.add_argument("--quiet", action="store_true", help="no progress bar, no printed summary")
    cg = sub.add_parser(
        "codegen-curve",
        help="emit the C jet function of a scenario's curve",
        description="Emit the C jet function of the scenario's curve (quadpath.derive.curve_printer).",
    )
    cg.add_argument("scenario", help="scenario TOML file")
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


def write_timeseries(ts: Mapping[str, np.ndarray], file: str | FilePath) -> FilePath:
    """Write the time series as CSV: header :data:`TIMESERIES_COLUMNS` (then any extra columns),
    one row per sample, full double precision (``repr`` of each float)."""
    missing = [c for c in TIMESERIES_COLUMNS if c not in ts]
    if missing:
        raise ValueError(f"timeseries: missing column(s) {', '.join(missing)}")
    columns = list(TIMESERIES_COLUMNS) + [c for c in ts if c not in TIMESERIES_COLUMNS]
    n = len(ts["t"])
    data = np.column_stack([np.asarray(ts[c], dtype=float).reshape(n) for c in columns])
    file = FilePath(file)
    with file.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in data.tolist():
            writer.writerow([repr(v) for v in row])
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
    """The summary as aligned ``key: value`` lines for the terminal."""
    lines = []
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{k}={_fmt(v)}" for k, v in value.items())
            lines.append(f"{key:<{width}}  {inner}")
        else:
            lines.append(f"{key:<{width}}  {_fmt(value)}")
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


# ---------------------------------------------------------------------------------------------
# Commands.
# ---------------------------------------------------------------------------------------------


def _simulate(args: argparse.Namespace) -> int:
    file = FilePath(args.scenario) if args.scenario else default_scenario_path()
    scenario = load_scenario(file)
    out = FilePath(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"{out}: cannot create the output directory: {exc.strerror}") from None
    try:
        flight = run_scenario(scenario, progress=not args.quiet)
    except ScenarioError:
        raise
    except ValueError as exc:  # the flight itself failed (e.g. left the tube in continuous mode)
        raise _RunError(f"{file}: simulation failed: {str(exc).splitlines()[0]}") from None
    write_timeseries(flight.timeseries, out / "timeseries.csv")
    write_summary(flight.summary, out / "summary.json")
    (out / "scenario.toml").write_text(file.read_text(encoding="utf-8"), encoding="utf-8")
    if not args.no_plots:
        from quadpath.results.plots import write_plots

        obj = scenario.objective
        write_plots(
            flight.timeseries,
            flight.path_points,
            out,
            reference_speed=scenario.reference.speed,
            dist_max=obj.dist_max,
            speed_error_max=obj.speed_error_max * scenario.reference.speed,
            yaw_error_max=math.radians(obj.yaw_error_max_deg),
            transient=obj.transient,
            rotor_max=flight.rotor_max,
            title=f"{scenario.name}: {scenario.path.type}, V* = {scenario.reference.speed:g} m/s",
        )
    if not args.quiet:
        meta = flight.result.meta
        print(f"scenario {scenario.name} ({file})")
        print(format_summary(flight.summary))
        wall = meta.get("wall_time_s")
        if wall:
            sim_s = scenario.simulation.duration
            print(f"simulated {sim_s:g} s in {wall:.2f} s wall ({sim_s / wall:.1f}x real time)")
        print(
            f"wrote {out / 'timeseries.csv'}, {out / 'summary.json'}"
            + ("" if args.no_plots else " and plots")
        )
    return 0


def _codegen_curve(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    try:
        module = importlib.import_module("quadpath.derive.curve_printer")
    except ModuleNotFoundError as exc:
        if exc.name != "quadpath.derive.curve_printer":
            raise
        print(
            "quadpath: error: codegen-curve: quadpath.derive.curve_printer is not installed",
            file=sys.stderr,
        )
        return 1
    from quadpath.flight.engine.jets import c_jet_path  # built-in curves: their SymPy form

    path = c_jet_path(build_path(scenario.path, scenario.source))
    out = FilePath(args.out)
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadpath`` console script; returns the exit status."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            raise _UsageError("expected a command: simulate, campaign, codegen-curve or codegen-gains (see quadpath -h)")
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "codegen-gains":
            return _codegen_gains(args)
        if args.command == "campaign":
            from quadpath.campaign import load_campaign, run_campaign

            run_campaign(load_campaign(args.campaign), args.out, workers=args.workers,
                         scheduler=args.scheduler, progress=not args.quiet)
            print(f"wrote {FilePath(args.out) / 'flights.parquet'} and {FilePath(args.out) / 'report.md'}")
            return 0
        return _codegen_curve(args)
    except (_UsageError, ScenarioError) as exc:
        message = " ".join(str(exc).split("\n")[0].split())
        print(f"quadpath: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _RunError as exc:
        print(f"quadpath: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("quadpath: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
