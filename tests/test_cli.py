"""The quadpath command line: output files, exit status 2 with one line on bad input, and every
example scenario meeting objective (5)."""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from quadpath import cli
from quadpath.scenario import (
    SUMMARY_KEYS,
    TIMESERIES_COLUMNS,
    default_scenario_path,
    example_scenario_paths,
    load_scenario,
    parse_scenario,
    run_scenario,
)

SHORT = """
name = "short"
[path]
type = "circle"
radius = 1.5
center = [0.0, 0.0, 1.0]

[reference]
speed = 1.0

[controller]
type = "observer"

[simulation]
duration = 1.0

[initial]
offset_e1 = 0.1
offset_e2 = 0.0

[objective]
transient = 0.5
"""


def _bad_input(capsys, argv) -> str:
    status = cli.main(argv)
    captured = capsys.readouterr()
    assert status == 2
    assert captured.out == ""
    lines = captured.err.strip("\n").split("\n")
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("quadpath: error: ")
    return lines[0]


def test_missing_scenario_file(capsys, tmp_path):
    line = _bad_input(capsys, ["simulate", str(tmp_path / "nope.toml"), "--out", str(tmp_path)])
    assert "nope.toml: no such scenario file" in line


def test_toml_syntax_error(capsys, tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[path\ntype = 'circle'\n")
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "broken.toml: TOML syntax error" in line
    assert not (tmp_path / "o").exists()


def test_invalid_field_names_the_field(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(SHORT.replace("speed = 1.0", "speed = -1"))
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert (
        line == f"quadpath: error: {f}: reference.speed: expected a positive number in m/s, got -1"
    )


def test_unknown_key_is_bad_input(capsys, tmp_path):
    f = tmp_path / "typo.toml"
    f.write_text(SHORT.replace("radius = 1.5", "raduis = 1.5"))
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "path.raduis: unknown key" in line


def test_invalid_curve_is_bad_input(capsys, tmp_path):
    f = tmp_path / "expr.toml"
    f.write_text(
        SHORT.replace(
            'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]',
            'type = "parametric"\nx = "cos(s"\ny = "sin(s)"\nz = "1"\ns_range = [0, 6]',
        )
    )
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "path.x: syntax error" in line


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--frobnicate"],
        ["fly"],
        [],
        ["simulate", "a.toml", "b.toml"],
        ["codegen-curve", "x.toml"],  # --out is required
    ],
)
def test_bad_flags_exit_2_with_one_line(capsys, argv):
    _bad_input(capsys, argv)


def test_help_exits_0(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", "--help"])
    assert info.value.code == 0
    assert "--out" in capsys.readouterr().out


def test_simulate_writes_timeseries_summary_and_plots(capsys, tmp_path):
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "out"
    status = cli.main(["simulate", str(f), "--out", str(out), "--quiet"])
    assert status == 0
    with (out / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], rows[1:]
    assert header[: len(TIMESERIES_COLUMNS)] == list(TIMESERIES_COLUMNS)
    sim = load_scenario(f)
    rate = sim.controller.rate
    assert len(data) == pytest.approx(sim.simulation.duration * rate + 1, abs=1)
    col = {name: [float(r[i]) for r in data] for i, name in enumerate(header)}
    assert col["t"][0] == 0.0
    assert col["t"][-1] == pytest.approx(1.0, abs=1.5 / rate)
    assert all(math.isfinite(v) for name in TIMESERIES_COLUMNS for v in col[name])
    # The start is 0.1 m off the path along n1 (initial.offset_e1), on it along n2.
    assert col["e1"][0] == pytest.approx(0.1, abs=1e-6)
    assert col["dist"][0] == pytest.approx(0.1, abs=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["transient_s"] == 0.5
    assert summary["thresholds"]["dist_max"] == 0.02
    assert summary["max_dist"] >= 0.1 - 1e-6
    for png in ("path_3d.png", "deviations.png", "speed_attitude.png", "rotor_forces.png"):
        data = (out / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, png
    assert (out / "scenario.toml").read_text() == SHORT
    assert capsys.readouterr().out == ""


def test_simulate_prints_the_summary(capsys, tmp_path):
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    assert cli.main(["simulate", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert "max_dist_after_transient" in printed and "objective_5_met" in printed
    assert not (tmp_path / "o" / "path_3d.png").exists()


def test_simulate_without_a_scenario_flies_the_builtin_default():
    """No SCENARIO argument: the shipped default (loaded here; it is flown in full in
    test_example_scenario_meets_objective_5)."""
    scenario, file, _, _ = cli._load(None, [])
    assert file == default_scenario_path() and scenario.name == "default"


def test_default_output_folder_is_named_for_the_scenario(capsys, tmp_path, monkeypatch):
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["simulate", str(f), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("scenario short")
    assert (tmp_path / "out" / "short" / "summary.json").is_file()


def test_console_script_is_installed_and_reports_bad_flags(tmp_path):
    assert default_scenario_path().name == "default.toml"
    script = shutil.which("quadpath") or str(Path(sys.executable).with_name("quadpath"))
    if not Path(script).exists():
        pytest.skip("the quadpath console script is not installed in this environment")
    done = subprocess.run(
        [script, "simulate", "--bogus"], check=False, capture_output=True, text=True
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("quadpath: error: ")


def test_codegen_curve_reports_or_writes(capsys, tmp_path):
    f = tmp_path / "expr.toml"
    f.write_text(
        SHORT.replace(
            'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]',
            'type = "parametric"\nx = "1.5*cos(s)"\ny = "1.5*sin(s)"\nz = "1"\n'
            "s_range = [0, 6.283185307179586]\nclosed = true",
        )
    )
    status = cli.main(["codegen-curve", str(f), "--out", str(tmp_path / "c")])
    captured = capsys.readouterr()
    try:
        import quadpath.derive.curve_printer  # noqa: F401
    except ModuleNotFoundError:
        assert status == 1
        assert "quadpath.derive.curve_printer is not installed" in captured.err
        return
    assert status == 0
    assert any((tmp_path / "c").iterdir())
    spline = next(f for f in example_scenario_paths() if f.stem == "spline")
    assert cli.main(["codegen-curve", str(spline), "--out", str(tmp_path / "sp")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "sp").iterdir()) == [".c", ".h"]
    circle = tmp_path / "circle.toml"  # built-in curves too (their SymPy form)
    circle.write_text(SHORT)
    assert cli.main(["codegen-curve", str(circle), "--out", str(tmp_path / "c2")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "c2").iterdir()) == [".c", ".h"]


# ---------------------------------------------------------------------------------------------
# Objective (5) on every example scenario (the full flights are the expensive part).
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("file", example_scenario_paths(), ids=lambda p: p.stem)
def test_example_scenario_meets_objective_5(file):
    scenario = load_scenario(file)
    flight = run_scenario(scenario, progress=False)
    s = flight.summary
    assert s["objective_5_met"], {k: s[k] for k in SUMMARY_KEYS}
    assert s["max_dist_after_transient"] <= 0.02  # objective (5) as the issue states it
    assert s["max_speed_error_after_transient"] <= 0.02 * scenario.reference.speed
    assert s["max_yaw_error_after_transient"] <= math.radians(1.0)
    # ... from a 0.5 m start offset, with a transient of at most 10 s and at least 5 s after it.
    assert math.hypot(scenario.initial.offset_e1, scenario.initial.offset_e2) == pytest.approx(0.5)
    assert s["max_dist"] >= 0.5 - 1e-9
    assert s["transient_s"] <= 10.0
    assert scenario.simulation.duration - s["transient_s"] >= 5.0


def test_objective_thresholds_from_the_scenario_reach_the_summary():
    scenario = parse_scenario(SHORT.replace("transient = 0.5", "transient = 0.5\ndist_max = 0.5"))
    flight = run_scenario(scenario, progress=False)
    assert flight.summary["thresholds"]["dist_max"] == 0.5
    assert flight.summary["transient_s"] == 0.5


def test_start_closer_to_another_coil_is_bad_input(capsys, tmp_path):
    """0.3 m up from a helix whose coils are 0.5 m apart, 0.4 m out: the next coil is nearer
    (0.45 m) than the path point the offset was measured from, so the global search would lock
    onto the wrong coil. Refused before flying."""
    f = tmp_path / "coils.toml"
    f.write_text(
        SHORT.replace(
            'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]',
            'type = "helix"\nradius = 1.5\npitch = 0.5\nturns = 4',
        ).replace("offset_e1 = 0.1\noffset_e2 = 0.0", "offset_e1 = 0.4\noffset_e2 = 0.3")
    )
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "initial.offset_e1, initial.offset_e2: the start point, 0.5 m from the path" in line
    assert not (tmp_path / "o" / "timeseries.csv").exists()


def test_continuous_state_feedback_scenario_runs(tmp_path):
    """simulation.mode = "continuous" (eq. 21 inside the integrator) goes through the same
    pipeline; rows are plant steps (dt), the linear deviation dynamics shrink the offset."""
    text = SHORT.replace('type = "observer"', 'type = "state"').replace(
        "duration = 1.0", 'duration = 1.0\ndt = 0.002\nmode = "continuous"'
    )
    flight = run_scenario(parse_scenario(text), progress=False)
    t = flight.timeseries["t"]
    assert len(t) == 501 and t[1] == pytest.approx(0.002)
    assert flight.timeseries["dist"][-1] < 0.1
    assert flight.result.meta["mode"] == "continuous"


def test_open_path_too_short_for_the_flight_is_bad_input(capsys, tmp_path):
    f = tmp_path / "short_line.toml"
    f.write_text(
        SHORT.replace(
            'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]',
            'type = "line"\nstart = [0, 0, 1]\nend = [0.8, 0, 1]',
        )
    )
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "simulation.duration: the flight needs reference.speed x duration = 1 m of path" in line
    summary_keys = run_scenario(parse_scenario(SHORT), progress=False).summary
    assert summary_keys["scenario"] == "short" and summary_keys["controller"] == "observer"


# ---------------------------------------------------------------------------------------------
# Built-in names, listing, schema, overrides, version.
# ---------------------------------------------------------------------------------------------

SHORT_SET = ["--set", "simulation.duration=1", "--set", "objective.transient=0.5"]


def test_builtin_name_and_overrides(capsys, tmp_path):
    out = tmp_path / "o"
    argv = ["simulate", "circle", *SHORT_SET, "--set", "reference.speed=0.5", "--out", str(out),
            "--quiet", "--no-plots"]
    assert cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "circle" and summary["reference_speed"] == 0.5
    assert summary["overrides"][-1] == "reference.speed=0.5"
    flown = json.loads((out / "scenario.json").read_text())
    assert flown["simulation"]["duration"] == 1 and flown["reference"]["speed"] == 0.5


@pytest.mark.parametrize(
    ("setting", "fragment"),
    [
        ("reference.speed=-1", "reference.speed: expected a positive number"),
        ("path.raduis=2", "path.raduis: unknown key"),
        ("reference.speed", "--set reference.speed: expected section.key=value"),
        ("path..x=1", "expected a dotted key"),
        ("disturbances.wind[3].start=1", "out of range"),
    ],
)
def test_bad_overrides_are_bad_input(capsys, tmp_path, setting, fragment):
    line = _bad_input(capsys, ["simulate", "circle", "--set", setting, "--out", str(tmp_path / "o")])
    assert fragment in line
    assert not (tmp_path / "o").exists()


def test_unknown_builtin_name_lists_the_names(capsys):
    line = _bad_input(capsys, ["simulate", "circel"])
    assert "circel: no such scenario file or built-in scenario" in line and "figure-eight" in line


def test_scenarios_lists_every_builtin_with_its_description(capsys):
    assert cli.main(["scenarios"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == len(example_scenario_paths())
    line = next(p for p in printed if p.startswith("circle "))
    assert load_scenario(next(f for f in example_scenario_paths() if f.stem == "circle")
                         ).description in line


def test_schema_prints_every_section_and_registry(capsys):
    from quadpath.scenario import CONTROLLER_TYPES, PATH_TYPES, SCHEMA, WIND_TYPES

    assert cli.main(["schema"]) == 0
    text = capsys.readouterr().out
    for sec in SCHEMA:
        if sec.name:
            assert f"[{sec.name}]" in text, sec.name
        for f in sec.fields:
            assert f"  {f.key} = " in text, f.key
    for name in (*PATH_TYPES, *WIND_TYPES, *CONTROLLER_TYPES):
        assert f'type = "{name}"' in text
    assert "poles = positive number (1/s)" in text  # a number, not a list


def test_controller_table_is_optional():
    sc = parse_scenario(SHORT.replace('[controller]\ntype = "observer"\n', ""))
    assert sc.controller.type == "observer" and sc.controller.rate == 500.0


def test_version_and_python_m(capsys):
    import quadpath

    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"quadpath {quadpath.__version__}"
    done = subprocess.run([sys.executable, "-m", "quadpath", "--version"], check=False,
                          capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == f"quadpath {quadpath.__version__}"


# ---------------------------------------------------------------------------------------------
# The output folder.
# ---------------------------------------------------------------------------------------------


def _short_file(tmp_path) -> Path:
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    return f


def test_a_rerun_leaves_nothing_stale(tmp_path, capsys):
    f, out = _short_file(tmp_path), tmp_path / "o"
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet"]) == 0
    assert (out / "path_3d.png").is_file()
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["scenario.json", "scenario.toml",
                                                     "summary.json", "timeseries.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "short.toml"]  # no temporaries


@pytest.mark.parametrize("kind", ["empty", "file", "foreign", "dir-named-like-output", "cwd"])
def test_bad_out_is_bad_input_and_touches_nothing(tmp_path, capsys, monkeypatch, kind):
    f = _short_file(tmp_path)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    if kind == "empty":
        arg = ""
    elif kind == "file":
        out.write_text("mine")
        arg = str(out)
    elif kind == "cwd":
        arg = "."
    else:
        out.mkdir()
        (out / ("notes.txt" if kind == "foreign" else "timeseries.csv")).mkdir()
        arg = str(out)
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    line = _bad_input(capsys, ["simulate", str(f), "--out", arg])
    assert "--out" in line
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before


def test_check_exits_3_when_objective_5_is_not_met(tmp_path, capsys):
    f = _short_file(tmp_path)  # 1 s from a 0.1 m offset: not yet within 2 cm at 0.5 s
    status = cli.main(["simulate", str(f), "--out", str(tmp_path / "o"), "--quiet", "--no-plots",
                       "--check"])
    assert status == 3
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["objective_5_met"] is False


def test_extreme_but_legal_request_flies_and_says_diverged(tmp_path, capsys):
    f = _short_file(tmp_path)
    wind = 'disturbances.wind=[{type = "constant", velocity = [1e6, 0, 0], drag = 0.01}]'
    status = cli.main(["simulate", str(f), "--set", wind, "--out", str(tmp_path / "o"),
                       "--quiet", "--no-plots"])
    assert status == 0
    err = capsys.readouterr().err
    assert err.startswith("quadpath: warning: short: the flight diverged")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["diverged"] is True and summary["diverged_reason"]


def test_summary_units_provenance_and_record_rate(tmp_path, capsys):
    import quadpath

    f, out = _short_file(tmp_path), tmp_path / "o"
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet", "--no-plots",
                     "--record-rate", "50"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["quadpath_version"] == quadpath.__version__
    assert len(summary["scenario_sha256"]) == 64 and summary["diverged"] is False
    assert summary["units"]["max_yaw_error_after_transient"] == "rad"
    assert summary["max_yaw_error_after_transient_deg"] == pytest.approx(
        math.degrees(summary["max_yaw_error_after_transient"]))
    assert summary["max_speed_error_after_transient_pct"] == pytest.approx(
        100 * summary["max_speed_error_after_transient"] / 1.0)
    assert summary["gains"]["k"] == 30.0 and summary["seeds"] == {"noise": 0}
    with (out / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))[1:]
    assert len(rows) == 51 and float(rows[1][0]) == pytest.approx(0.02)
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "p"),
                               "--record-rate", "300"])
    assert "--record-rate" in line


def test_parquet_timeseries(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    f, out = _short_file(tmp_path), tmp_path / "o"
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet", "--no-plots",
                     "--timeseries", "parquet"]) == 0
    table = pq.read_table(out / "timeseries.parquet")
    assert table.column_names[: len(TIMESERIES_COLUMNS)] == list(TIMESERIES_COLUMNS)
    assert table.num_rows == 501


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_plot_formats(tmp_path, capsys, fmt):
    f, out = _short_file(tmp_path), tmp_path / "o"
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet", "--plot-format", fmt]) == 0
    names = sorted(p.name for p in out.glob(f"*.{fmt}"))
    assert names == sorted(f"{n}.{fmt}" for n in ("path_3d", "deviations", "speed_attitude",
                                                  "rotor_forces"))


def test_outputs_doc_names_every_column_and_summary_key(tmp_path, capsys):
    """docs/outputs.md documents each CSV column and each summary.json key the CLI writes."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "outputs.md").read_text()
    documented = set()
    for line in doc.splitlines():
        if line.startswith("| `"):
            first = line.split("|")[1]
            documented |= {part.strip("` ") for part in first.split(",")}
    f, out = _short_file(tmp_path), tmp_path / "o"
    assert cli.main(["simulate", str(f), "--out", str(out), "--quiet", "--no-plots"]) == 0
    with (out / "timeseries.csv").open() as fh:
        header = next(csv.reader(fh))
    summary = json.loads((out / "summary.json").read_text())
    assert set(header) <= documented, set(header) - documented
    assert set(summary) <= documented, set(summary) - documented


def test_a_curve_too_slow_to_build_is_bad_input(capsys, tmp_path, monkeypatch):
    """The build of the path has a CPU-time budget: here shrunk so that an ordinary expression
    curve exceeds it (the real budget catches expressions whose derivatives explode)."""
    monkeypatch.setattr(cli, "BUILD_SECONDS", 0.01)
    f = tmp_path / "expr.toml"
    f.write_text(SHORT.replace(
        'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]',
        'type = "parametric"\nx = "1.5*cos(s) + 0.1*sin(3*s)"\ny = "1.5*sin(s)"\nz = "1"\n'
        "s_range = [0, 6.283185307179586]\nclosed = true",
    ))
    line = _bad_input(capsys, ["simulate", str(f), "--out", str(tmp_path / "o")])
    assert "path: the curve took more than 0.01 s of CPU time to build" in line
    assert not (tmp_path / "o").exists()
