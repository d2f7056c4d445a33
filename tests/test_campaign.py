"""Campaigns (quadpath.campaign): the same Parquet rows whatever the number of workers, on a
LocalCluster and on a real `dask scheduler` + two `dask worker` processes; a killed campaign
resumed equals an uninterrupted one; a bad draw fails before any flight, naming the key."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from quadpath import cli
from quadpath.campaign import CampaignError, execute, load_campaign, parse_campaign, run_campaign, store
from quadpath.campaign.draws import plan_flights
from quadpath.results.metrics import summarize
from quadpath.scenario import run_scenario

# 10 draws x 2 grid points = 20 short flights on two cheap bases, every kind of draw and a set
# expression; flights that cannot meet objective (5) in 0.6 s are fine (rows are compared).
CAMPAIGN = """
[campaign]
name = "tiny"
base = ["circle", "line"]
flights = 10
seed = 7
[campaign.draw]
"disturbances.mass_mismatch" = {uniform = [-0.1, 0.1]}
"disturbances.seed" = {integers = [0, 1000000]}
"controller.k" = {choice = [25.0, 30.0]}
offset = {normal = [0.0, 0.05]}
[campaign.grid]
"reference.speed" = [0.5, 1.0]
[campaign.set]
"simulation.duration" = {duration}
"objective.transient" = 0.3
"initial.offset_e1" = {expr = "offset"}
"disturbances.noise_position" = 5e-4
[campaign.thresholds.wide]
dist_max = 0.5
speed_error_max = 0.5
yaw_error_max_deg = 5.0
"""


def _write(tmp: Path, duration: float = 0.6, text: str = CAMPAIGN) -> Path:
    file = tmp / "tiny.toml"
    file.write_text(text.replace("{duration}", repr(duration)), encoding="utf-8")
    return file


def _rows(out: Path) -> list[dict]:
    table = store.read_rows(out)
    assert table is not None
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in table.to_pylist()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign flown on a 1-worker LocalCluster."""
    tmp = tmp_path_factory.mktemp("reference")
    run_campaign(load_campaign(_write(tmp)), tmp / "out", workers=1, progress=False)
    return _rows(tmp / "out")


def test_rows_hold_the_inputs_and_the_metrics(reference, tmp_path):
    campaign = load_campaign(_write(tmp_path))
    assert [r["flight"] for r in reference] == list(range(20))
    assert {r["base"] for r in reference} == {"circle", "line"}
    planned = {p.flight: p for p in plan_flights(campaign)}
    for row in reference:
        assert row["error"] is None
        p = planned[row["flight"]]
        assert row["reference.speed"] == p.scenario.reference.speed
        assert row["disturbances.mass_mismatch"] == p.scenario.disturbances.mass_mismatch
        assert p.scenario.initial.offset_e1 == row["offset"]
        for key in ("max_dist_after_transient", "max_speed_error_after_transient", "max_yaw_error_after_transient",
                    "rotor_saturation_fraction"):
            assert row[key] >= 0
        assert isinstance(row["objective_5_met"], bool) and isinstance(row["wide_met"], bool)
        # the criteria a miss breaks: none when met; distance and yaw exactly those above the threshold
        for name, th in (("objective_5", {"dist_max": 0.02, "yaw_error_max_deg": 1.0}),
                         ("wide", {"dist_max": 0.5, "yaw_error_max_deg": 5.0})):
            broken = row[f"{name}_broken"].split("+") if row[f"{name}_broken"] else []
            assert (broken == []) == row[f"{name}_met"]
            assert set(broken) <= {"dist", "speed", "yaw"}
            assert ("dist" in broken) == (row["max_dist_after_transient"] > th["dist_max"])
            assert ("yaw" in broken) == (row["max_yaw_error_after_transient"] > math.radians(th["yaw_error_max_deg"]))
    # the same draw at both grid points, different draws differ
    assert reference[0]["disturbances.seed"] == reference[1]["disturbances.seed"]
    assert reference[0]["reference.speed"] != reference[1]["reference.speed"]
    assert len({r["disturbances.seed"] for r in reference}) > 5


def test_two_workers_give_the_same_rows(reference, tmp_path):
    out = tmp_path / "out"
    run_campaign(load_campaign(_write(tmp_path)), out, workers=2, progress=False)
    assert _rows(out) == reference
    text = (out / "report.md").read_text()
    assert "| circle | 10 |" in text and "plots/success_per_base.png" in text
    for name in ("success_per_base.png", "histograms.png", "success_vs_reference.speed.png",
                 "success_vs_disturbances.mass_mismatch.png"):
        assert (out / "plots" / name).stat().st_size > 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_a_real_scheduler_and_two_workers_give_the_same_rows(reference, tmp_path):
    dask = Path(sys.executable).parent / "dask"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    log = open(tmp_path / "dask.log", "wb")  # noqa: SIM115 - closed in finally
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], stdout=log, stderr=log, start_new_session=True))
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--no-dashboard", "--host", "127.0.0.1"],
                                          stdout=log, stderr=log, start_new_session=True))
        from dask.distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
        out = tmp_path / "out"
        run_campaign(load_campaign(_write(tmp_path)), out, scheduler=address, progress=False)
        assert _rows(out) == reference
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()


def test_a_killed_campaign_resumes_to_the_same_rows(reference, tmp_path):
    file = _write(tmp_path)
    out = tmp_path / "out"
    script = ("import sys; from quadpath.campaign import load_campaign, run_campaign; "
              "run_campaign(load_campaign(sys.argv[1]), sys.argv[2], workers=1, progress=False, batch_rows=2)")
    proc = subprocess.Popen([sys.executable, "-c", script, str(file), str(out)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list(store.dataset_dir(out).glob("part-*.parquet")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the campaign ended before it was killed"
            time.sleep(0.05)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = store.done_flights(out)
    assert 0 < len(done) < 20
    run_campaign(load_campaign(file), out, workers=1, progress=False)
    assert _rows(out) == reference


def test_paths_are_built_once_per_base(tmp_path):
    execute._SHARED.paths.clear()
    campaign = load_campaign(_write(tmp_path))
    for p in plan_flights(campaign, range(6)):
        assert execute.fly(p, {})["error"] is None
    assert len(execute._SHARED.paths) == 2


@pytest.mark.parametrize("engine", ["python", "c"])
def test_a_row_equals_the_summary_of_flying_that_flight_alone(tmp_path, engine):
    """Flights of one worker share their base's path, controller and projector
    (scenario.run.SharedBuilds); each row still equals what a lone `quadpath simulate` of that
    flight (run_scenario from scratch) reports, whatever flew before it on the worker."""
    text = CAMPAIGN.replace('seed = 7', f'seed = 7\nengine = "{engine}"').replace(
        'offset = {normal', 'gust_seed = {integers = [0, 1000]}\noffset = {normal').replace(
        '"disturbances.noise_position" = 5e-4', '"disturbances.noise_position" = 5e-4\n'
        '"disturbances.wind" = [{type = "gust", force = [0.01, 0.01, 0.01], seed = {expr = "gust_seed"}},'
        ' {type = "step", velocity = [1.0, 0.5, 0.0], drag = 0.01, start = 0.2}]')
    campaign = load_campaign(_write(tmp_path, text=text))
    planned = plan_flights(campaign, [5, 0, 2, 7, 1, 4])  # both bases, both speeds, several draws each
    execute._SHARED.paths.clear()
    rows = [execute.fly(p, campaign.thresholds) for p in planned]
    for p, row in zip(planned, rows, strict=True):
        assert row["error"] is None
        alone = run_scenario(p.scenario)
        for name, _ in store.METRICS:
            assert row[name] == alone.summary[name], (p.flight, name)
        wide = summarize(alone.result, transient=p.scenario.objective.transient, **campaign.thresholds["wide"])
        assert row["wide_met"] == wide["objective_5_met"]


def test_flights_are_seeded_by_index(tmp_path):
    campaign = load_campaign(_write(tmp_path))
    full = plan_flights(campaign)
    some = plan_flights(campaign, [13, 4])
    assert [p.inputs for p in some] == [full[13].inputs, full[4].inputs]


@pytest.mark.parametrize(("change", "key"), [
    ('"controller.k" = {choice = [25.0, 30.0]}', None),
    ('"controller.k" = {choice = [25.0, -30.0]}', 'campaign.draw."controller.k"'),
    ('"controller.k" = {uniform = [30.0, 20.0]}', 'campaign.draw."controller.k"'),
    ('"controller.k" = {gauss = [30.0, 2.0]}', 'campaign.draw."controller.k"'),
    ('"controller.kk" = {uniform = [20.0, 30.0]}', 'campaign.draw."controller.kk"'),
    ('"disturbances.mass_mismatch" = {uniform = [-0.1, 2.5]}', None),
])
def test_a_bad_draw_fails_before_any_flight_naming_the_key(tmp_path, change, key):
    text = CAMPAIGN.replace('"controller.k" = {choice = [25.0, 30.0]}', change)
    if change.startswith('"disturbances.mass_mismatch"'):
        text = text.replace('"disturbances.mass_mismatch" = {uniform = [-0.1, 0.1]}\n', "", 1)
        key = 'campaign.draw."disturbances.mass_mismatch"'
    file = _write(tmp_path, text=text)
    if key is None:
        load_campaign(file)
        return
    out = tmp_path / "out"
    with pytest.raises(CampaignError) as err:
        run_campaign(load_campaign(file), out, workers=1, progress=False)
    assert key in str(err.value) and "\n" not in str(err.value)
    assert not out.exists()


def test_cli_reports_a_bad_campaign_in_one_line_with_exit_2(tmp_path, capsys):
    text = CAMPAIGN.replace('"objective.transient" = 0.3', '"objective.transient" = {expr = "offset + nope"}')
    file = _write(tmp_path, text=text)
    assert cli.main(["campaign", str(file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadpath: error:") and "nope" in err and "campaign.set" in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_campaign_schema_errors_name_the_key():
    with pytest.raises(CampaignError, match="campaign.base"):
        parse_campaign('[campaign]\nbase = ["no-such-scenario"]\nflights = 1\n')
    with pytest.raises(CampaignError, match="campaign.flights"):
        parse_campaign('[campaign]\nbase = ["circle"]\nflights = 0\n')
    with pytest.raises(CampaignError, match="campaign.thresholds.objective_5"):
        parse_campaign('[campaign]\nbase = ["circle"]\nflights = 1\n[campaign.thresholds.objective_5]\n'
                       'dist_max = 1\nspeed_error_max = 1\nyaw_error_max_deg = 1\n')
    with pytest.raises(CampaignError, match="campaign.repeat"):
        parse_campaign('[campaign]\nbase = ["circle"]\nflights = 1\nrepeat = 2\n')
    with pytest.raises(CampaignError, match='campaign.grid."reference.speed"'):
        parse_campaign('[campaign]\nbase = ["circle"]\nflights = 1\n[campaign.grid]\n"reference.speed" = [1, "a"]\n')


def test_the_monte_carlo_campaign_is_valid():
    campaign = load_campaign(Path(__file__).resolve().parent.parent / "scenarios" / "campaigns" / "monte-carlo.toml")
    planned = plan_flights(campaign)
    assert len(planned) == 200 and len({p.base for p in planned}) == 9
    for p in planned[:20]:
        d = p.scenario.disturbances
        assert abs(p.inputs["disturbances.mass_mismatch"]) <= 0.2 and d.noise_position == 5e-4
        assert (p.scenario.initial.offset_e1**2 + p.scenario.initial.offset_e2**2) ** 0.5 <= 0.5
        step, gust = d.wind
        assert (step.velocity[0] ** 2 + step.velocity[1] ** 2) ** 0.5 <= 2.5 and gust.seed == p.inputs["gust_seed"]
