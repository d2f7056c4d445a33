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
    capsys.readouterr()
    circle = tmp_path / "circle.toml"
    circle.write_text(SHORT)
    line = _bad_input(capsys, ["codegen-curve", str(circle), "--out", str(tmp_path / "c2")])
    assert line.startswith(f"quadpath: error: {circle}: path: expected an expression curve")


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
