"""The benchmark report machinery (bench/report.py) on tiny configurations: the Monte Carlo
section flown as a campaign (quadpath.campaign) and read from its Parquet rows, the parsers of
the embedded figures and the quadpath / RotorPy speed ratio."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from quadpath.campaign.draws import plan_flights

import bench.report

ROOT = Path(__file__).resolve().parents[1]
report = bench.report


def test_broken_counts_count_each_criterion_and_the_errors():
    rows = [{"error": None, "objective_5_broken": ""}, {"error": None, "objective_5_broken": "speed"},
            {"error": None, "objective_5_broken": "dist+speed+yaw"}, {"error": None, "objective_5_broken": "dist"},
            {"error": "ValueError: x", "objective_5_broken": None}]
    assert report.broken_counts(rows, "objective_5_broken") == {"dist": 2, "speed": 2, "yaw": 1, "error": 1}


def test_the_monte_carlo_campaign_with_the_report_overrides():
    """Overrides change what they name; without the gust every flight keeps its other draws."""
    base = report.mc_campaign()
    assert base.flights == 200 and base.seed == 2026 and len(base.bases) == 9
    c = report.mc_campaign(flights=12, seed=5, duration=3.0, engine="c")
    calm = report.mc_campaign(flights=12, seed=5, duration=3.0, engine="c", gust=False)
    for p, q in zip(plan_flights(c), plan_flights(calm), strict=True):
        assert p.inputs == q.inputs and p.base == q.base
        assert p.scenario.simulation.duration == 3.0 and p.scenario.objective.transient == 1.5
        assert p.scenario.simulation.engine == "c"
        assert [w.type for w in p.scenario.disturbances.wind] == ["step", "gust"]
        assert [w.type for w in q.scenario.disturbances.wind] == ["step"]
        assert q.scenario.disturbances.wind[0] == p.scenario.disturbances.wind[0]
    assert plan_flights(c)[0].inputs != plan_flights(report.mc_campaign(flights=1))[0].inputs
    with pytest.raises(ValueError, match="flights"):
        report.mc_campaign(flights=0)
    with pytest.raises(ValueError, match="duration"):
        report.mc_campaign(duration=-1.0)


def test_report_writes_the_monte_carlo_section(tmp_path):
    """Three 3 s flights and their gust-free twins through the campaign: the counts of the section
    are those of the Parquet rows, each miss names the criteria it breaks."""
    out = tmp_path / "benchmarks.md"
    rc = report.main(["--only", "monte-carlo", "--flights", "3", "--duration", "3", "--workers", "2",
                      "--ablation-flights", "3", "--no-progress", "--out", str(out)])
    assert rc == 0
    text = out.read_text()
    assert "## Monte Carlo: 3 flights" in text
    assert "-m bench.report --only monte-carlo --flights 3 --duration 3 --workers 2" in text
    assert "--flights 3 --no-gust --ablation-flights 0 --duration 3 --workers 2" in text
    assert "scenarios/campaigns/monte-carlo.toml" in text
    assert text.count("| flights breaking each criterion") == 2
    assert text.count("| the same first 3 flights without the random gust") == 2
    lines = [ln for ln in text.splitlines() if ln.startswith("| success rate")]
    assert len(lines) == 2
    for ln in lines:
        m = re.search(r"\| (\d+)/3 = [\d.]+ % \|", ln)
        assert m is not None and 0 <= int(m.group(1)) <= 3
    for base in ("circle", "default", "helix"):
        assert f"| {base} | 1 | " in text
    from quadpath.control.tuning import default_gains

    assert f"k = {default_gains().k:g}" in text


def test_the_section_reads_the_campaign_rows(monkeypatch):
    """The section tabulates the rows it is given: success, divergence and broken criteria per
    base, the worst misses with what they break."""

    def row(flight, base, met, broken, dist=0.01, diverged=False):
        return {"flight": flight, "base": base, "objective_5_met": met, "wide_met": met or broken == "speed",
                "objective_5_broken": broken, "wide_broken": "" if met or broken == "speed" else broken,
                "diverged": diverged, "error": None, "max_dist_after_transient": dist,
                "max_speed_error_after_transient": 0.05 if "speed" in broken else 0.001,
                "max_yaw_error_after_transient": 0.001, "rotor_saturation_fraction": 0.0, "speed": 1.0,
                "offset": 0.1, "disturbances.mass_mismatch": 0.05, "wind_speed": 1.0, "wind_start": 3.0}

    rows = [row(0, "circle", True, ""), row(1, "default", False, "speed"),
            row(2, "helix", False, "dist+speed", dist=2.0, diverged=True), row(3, "line", False, "speed")]
    monkeypatch.setattr(report, "fly_campaign", lambda c, workers, progress: (rows, 1.0))
    sec, got = report.monte_carlo_section(4, ablation_flights=0)
    assert got == rows
    values = {f.name.split(":")[0]: f.value for f in sec.figures}
    assert values["success rate, objective (5)"] == "1/4 = 25.0 %"
    assert values["success rate, wide"] == "3/4 = 75.0 %"
    assert values["flights that diverged / raised"] == "1 / 0"
    assert values["flights breaking each criterion of objective (5) (one flight can break several)"] == \
        "dist 1, speed 3, yaw 0; raised 0"
    notes = "\n".join(sec.notes)
    assert "| helix | 1 | 0/1 | 0/1 | 1 | 2 / 2 | 5 | 0.0573 | dist+speed 1 |" in notes
    assert "| circle | 1 | 1/1 | 1/1 | 0 | 0.01 / 0.01 | 0.1 | 0.0573 | - |" in notes
    worst = [ln for ln in sec.notes if ln.startswith("| 2 | helix |")]
    assert worst and worst[0].endswith("| yes | dist, speed |")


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
