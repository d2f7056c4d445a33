"""The benchmark report machinery (bench/report.py, bench/monte_carlo.py) on tiny configurations:
seeded draws, objective-(5) success counting, the parallel batch, the markdown report, the
parsers of the embedded figures and the quadpath / RotorPy speed ratio."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

import bench.monte_carlo
import bench.report

ROOT = Path(__file__).resolve().parents[1]
mc = bench.monte_carlo
report = bench.report

LOOSE = {"dist_max": 10.0, "speed_error_max": 10.0, "yaw_error_max_deg": 180.0}
IMPOSSIBLE = {"dist_max": 1e-12, "speed_error_max": 1e-12, "yaw_error_max_deg": 1e-12}


def _record(index, scenario, **met):
    return {"index": index, "scenario": scenario, "error": None,
            "scores": {k: {"met": v, "max_dist": 0.0, "max_speed_error": 0.0, "max_yaw_error_deg": 0.0}
                       for k, v in met.items()}}


def test_success_counts_by_threshold_and_group():
    records = [_record(0, "circle", strict=True, wide=True),
               _record(1, "circle", strict=False, wide=True),
               _record(2, "line", strict=False, wide=False),
               _record(3, "line", strict=True, wide=True)]
    counts = mc.success_counts(records, group=lambda r: r["scenario"])
    assert counts["strict"] == {"all": (2, 4), "circle": (1, 2), "line": (1, 2)}
    assert counts["wide"] == {"all": (3, 4), "circle": (2, 2), "line": (1, 2)}
    assert mc.success_counts(records)["strict"] == {"all": (2, 4)}


def test_criterion_failures_count_each_broken_threshold():
    th = {"dist_max": 0.02, "speed_error_max": 0.02, "yaw_error_max_deg": 1.0}

    def rec(d, v, y, error=None):
        return {"error": error, "scores": {"s": {"met": False, "max_dist": d, "max_speed_error": v,
                                                 "max_yaw_error_deg": y}}}

    records = [rec(0.01, 0.01, 0.5), rec(0.03, 0.01, 0.5), rec(0.03, 0.05, 2.0), rec(0.01, 0.021, 0.5),
               rec(float("nan"), 0.0, 0.0), rec(0.0, 0.0, 0.0, error="ValueError: x")]
    assert mc.criterion_failures(records, "s", th) == {"dist": 3, "speed": 2, "yaw": 1, "error": 1}


def test_draws_are_seeded_and_within_the_stated_ranges():
    config = mc.Config(flights=30, seed=7)
    a, b = mc.draw_flights(config), mc.draw_flights(config)
    assert a == b
    assert a != mc.draw_flights(mc.Config(flights=30, seed=8))
    assert [f["scenario"] for f in a[:len(mc.BASE_SCENARIOS)]] == list(mc.BASE_SCENARIOS)
    for f in a:
        assert math.hypot(f["offset_e1"], f["offset_e2"]) == pytest.approx(f["offset"])
        assert 0.0 <= f["offset"] <= 0.5
        assert -0.2 <= f["mass_mismatch"] <= 0.2
        assert 0.0 <= f["wind_speed"] <= 2.5
        assert 2.0 <= f["wind_start"] <= 6.0


def test_bad_configuration_names_the_field():
    with pytest.raises(ValueError, match="flights"):
        mc.Config(flights=0)
    with pytest.raises(ValueError, match="mass_mismatch"):
        mc.Config(mass_mismatch=-0.1)
    with pytest.raises(ValueError, match="scenarios"):
        mc.draw_flights(mc.Config(flights=1, scenarios=("no-such-scenario",)))
    with pytest.raises(ValueError, match="processes"):
        mc.run_batch([], processes=0, progress=False)


def test_monte_carlo_counts_objective_5_successes():
    """Three short circle flights: every flight meets absurdly loose thresholds and none meets
    impossible ones; the counts follow each flight's own summary; 2 processes give the same
    records as 1; a flight that raises is a failure with its message kept."""
    config = mc.Config(flights=3, seed=3, scenarios=("circle",), duration=3.0)
    flights = mc.draw_flights(config)
    thresholds = {"loose": LOOSE, "impossible": IMPOSSIBLE, "objective (5)": mc.STRICT}
    records = mc.run_batch(flights, thresholds=thresholds, processes=1, progress=False)
    assert [r["index"] for r in records] == [0, 1, 2]
    assert all(r["error"] is None for r in records)
    counts = mc.success_counts(records)
    assert counts["loose"]["all"] == (3, 3)
    assert counts["impossible"]["all"] == (0, 3)
    strict_met = sum(r["scores"]["objective (5)"]["met"] for r in records)
    assert counts["objective (5)"]["all"] == (strict_met, 3)
    for r in records:  # "met" is exactly the thresholds applied to the flight's maxima
        s = r["scores"]["objective (5)"]
        expected = (s["max_dist"] <= 0.02 and s["max_speed_error"] <= 0.02 and s["max_yaw_error_deg"] <= 1.0)
        assert s["met"] == expected
    parallel = mc.run_batch(flights, thresholds=thresholds, processes=2, progress=False)
    assert [r["scores"] for r in parallel] == [r["scores"] for r in records]

    broken = dict(flights[0], file=str(ROOT / "scenarios" / "does-not-exist.toml"))
    rec = mc.run_flight(broken, thresholds)
    assert rec["error"] is not None and "does-not-exist" in rec["error"]
    assert not any(s["met"] for s in rec["scores"].values())
    assert mc.success_counts([rec])["loose"]["all"] == (0, 1)


def test_report_writes_the_monte_carlo_section(tmp_path):
    out = tmp_path / "benchmarks.md"
    rc = report.main(["--only", "monte-carlo", "--flights", "3", "--duration", "3", "--processes", "2",
                      "--no-progress", "--out", str(out)])
    assert rc == 0
    text = out.read_text()
    assert "## Monte Carlo: 3 flights" in text
    assert "-m bench.monte_carlo --flights 3 --duration 3 --processes 2" in text
    assert f"{report.PY} -m bench.report --only monte-carlo --flights 3" in text
    assert text.count("| flights breaking each criterion") == 2
    assert text.count("| the same first 3 flights without the random gust") == 2
    assert "-m bench.monte_carlo --flights 3 --duration 3 --gust-std 0 --processes 2" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("| success rate")]
    assert len(lines) == 2
    for ln in lines:
        m = re.search(r"\| (\d+)/3 = [\d.]+ % \|", ln)
        assert m is not None and 0 <= int(m.group(1)) <= 3
    from quadpath.control.tuning import default_gains

    assert f"k = {default_gains().k:g}" in text


def test_embedded_figures_from_json_and_missing_toolchain(monkeypatch, tmp_path):
    figures = {
        "callgrind": {"total": 64640122, "steps": 10000, "per_step": 6464},
        "m4_run": {"instructions_per_step": {"mean": 6048, "max": 6280, "first_sample": 145320, "steps": 10000},
                   "stack_bytes": {"first_sample": 848, "regular_sample": 840}, "passed": True},
        "sizes": {"objects": {"quadpath_controller.o": {"text": 4700, "rodata": 32}},
                  "total": {"text": 4700, "rodata": 32}},
        "float_check": {"double_symbols": ["__aeabi_dadd"], "passed": False},
        "flight_gains": {"k": 30.0, "N": [1e4, 1e4, 1e3, 1e3]},
    }
    for name, data in figures.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(data))
    values = {target + ":" + label.split(",")[0]: value for label, value, target in report.embedded_figures(tmp_path)}
    assert "6464 per step (64,640,122 in 10,000 steps" in values["callgrind:host instructions per `qp_step`"]
    m4 = values["check:Cortex-M4 instructions per `qp_step`"]
    assert "6048 mean, 6280 max" in m4 and "145320 on the first sample" in m4 and "stack 840 B" in m4
    assert m4.endswith("embedded check passed")
    assert any(v and "quadpath_controller 4700 text + 32 rodata" in v for v in values.values())
    assert any(v == "FOUND: __aeabi_dadd" for v in values.values())
    assert report._harness_gains(tmp_path) == "k = 30, N = (10000, 10000, 1000, 1000), from flight_gains.json"
    (tmp_path / "m4_run.json").unlink()
    assert [v for _l, v, t in report.embedded_figures(tmp_path) if "Cortex" in _l] == [None]

    monkeypatch.setattr(report.shutil, "which", lambda name: None)
    sec = report.embedded_section()
    assert len(sec.figures) == 4
    assert all(f.value.startswith("not measured: toolchain missing") for f in sec.figures)
    assert [f.command.split(" PYTHON=")[0] for f in sec.figures] == [
        "make -C embedded callgrind", "make -C embedded check", "make -C embedded check", "make -C embedded check"]


def test_speed_ratio_runs_both_simulators():
    pytest.importorskip("rotorpy")
    r = report.speed_ratio(duration=0.2, rate=500.0, repeat=1)
    assert r["rotorpy_samples"] == 101  # 0.2 s at 500 Hz, both ends
    for key in ("quadpath_wall", "rotorpy_wall", "ratio_wall", "ratio_cpu"):
        assert math.isfinite(r[key]) and r[key] > 0
    with pytest.raises(ValueError, match="repeat"):
        report.speed_ratio(repeat=0)


def test_simulation_section_without_rotorpy(monkeypatch):
    def missing(*args, **kwargs):
        raise ImportError("No module named 'rotorpy'")

    monkeypatch.setattr(report, "_rotorpy_flight", missing)
    sec = report.simulation_section(duration=0.2, repeat=1, run_bench_simulation=False)
    assert len(sec.figures) == 1
    assert sec.figures[0].value == "not measured: No module named 'rotorpy'"
    assert "--only simulation --sim-duration 0.2" in sec.figures[0].command
