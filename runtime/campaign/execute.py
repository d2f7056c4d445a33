"""Flying a campaign on Dask: a ``LocalCluster`` on this machine (processes, one thread each) or
an existing scheduler by address; rows stream into the Parquet store as flights finish.

Workers receive validated scenarios (:class:`quadpath.campaign.draws.PlannedFlight`) and fly them
with :func:`quadpath.scenario.run_scenario`, reusing what the flights of a base scenario share
(:class:`quadpath.scenario.run.SharedBuilds`: the path, the controller with its observer tables and
compiled C, the start projector), built once per worker process, not once per flight.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import pathlib
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from quadpath.campaign import store
from quadpath.campaign.draws import PlannedFlight, plan_flights
from quadpath.campaign.spec import Campaign, CampaignError
from quadpath.scenario.run import SharedBuilds

_SHARED = SharedBuilds()
"""What the flights of a base scenario share, built in this (worker) process."""


_OUT_OF_REACH = 1e300
"""A threshold no flight breaks (to test one criterion of objective (5) at a time)."""


def broken_criteria(result: Any, transient: float | None, dist_max: float, speed_error_max: float,
                    yaw_error_max_deg: float) -> str:
    """The criteria of objective (5) that ``result`` breaks under these thresholds, ``"dist"``,
    ``"speed"``, ``"yaw"`` joined by ``"+"`` (``""`` when it meets them): the verdict of
    :func:`quadpath.results.metrics.summarize` with one criterion's threshold at a time."""
    from quadpath.results.metrics import summarize

    far = {"dist_max": _OUT_OF_REACH, "speed_error_max": _OUT_OF_REACH, "yaw_error_max_deg": _OUT_OF_REACH}
    one = {"dist": {"dist_max": dist_max}, "speed": {"speed_error_max": speed_error_max},
           "yaw": {"yaw_error_max_deg": yaw_error_max_deg}}
    return "+".join(c for c, th in one.items()
                    if not summarize(result, transient=transient, **(far | th))["objective_5_met"])


def fly(planned: PlannedFlight, thresholds: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Fly one planned flight; returns its Parquet row: the summary's metrics, and for objective
    (5) (``objective_5``, the base scenario's ``[objective]``) and every threshold set whether the
    flight meets it (``<name>_met``) and which criteria it breaks (``<name>_broken``,
    :func:`broken_criteria`). A flight that raises is a row with its ``error`` (the exception's
    one-line message), every ``<name>_met`` false and null metrics."""
    from quadpath.results.metrics import summarize
    from quadpath.scenario import run_scenario

    start = time.perf_counter()
    row: dict[str, Any] = {"flight": planned.flight, "base": planned.base, **planned.inputs, "error": None}
    try:
        scenario = planned.scenario
        flight = run_scenario(scenario, shared=_SHARED)
        for name, _ in store.METRICS:
            value = flight.summary.get(name)
            row[name] = None if isinstance(value, float) and math.isnan(value) else value
        obj = scenario.objective
        sets = {"objective_5": {"dist_max": obj.dist_max, "speed_error_max": obj.speed_error_max,
                                "yaw_error_max_deg": obj.yaw_error_max_deg}} | thresholds
        for name, th in sets.items():
            met = bool(flight.summary["objective_5_met"] if name == "objective_5"
                       else summarize(flight.result, transient=obj.transient, **th)["objective_5_met"])
            row[f"{name}_met"] = met
            row[f"{name}_broken"] = "" if met else broken_criteria(flight.result, obj.transient, **th)
    except Exception as exc:  # noqa: BLE001 - a failed flight is a result of the campaign
        text = str(exc).splitlines()[0] if str(exc) else ""
        row["error"] = f"{type(exc).__name__}: {text}"
        for name in ("objective_5", *thresholds):
            row[f"{name}_met"] = False
            row[f"{name}_broken"] = None
    row["wall_s"] = time.perf_counter() - start
    return row


def fly_batch(batch: list[PlannedFlight], thresholds: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    """Fly several planned flights in turn (one Dask task, :func:`fly`); returns their rows."""
    return [fly(p, thresholds) for p in batch]


MAX_TASK_FLIGHTS = 10
"""Most flights in one Dask task (several per task spare the scheduler a round trip per flight)."""

QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.tick.interval": "200ms",
    "distributed.scheduler.work-stealing": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 * 2**20,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 256 * 2**20,
}
"""Dask settings of the local cluster: the workers' statistical profiler off, the system monitor
and the event-loop health check slowed down and no work stealing (flights are independent and
queued on the scheduler): their periodic work otherwise takes CPU from the flights on the same
cores (measured: an idle 2-worker cluster used 5 % of a core in the client and 4 % per worker,
with these 2.7 % and 1.3 %). And glibc's allocator in the workers keeps the arrays of a flight
(up to 32 MB each, 256 MB free at most) for the next one instead of Dask's default trim at 64 kB,
which maps and faults in every large array afresh (measured on the Monte Carlo flights: 24000
page faults and 80 ms of system time per flight; with these 400 and 12 ms)."""


def flights_per_task(n_flights: int, n_threads: int) -> int:
    """Flights per Dask task: at most :data:`MAX_TASK_FLIGHTS`, and small enough that every
    worker thread gets about four tasks or more (so the last ones end together)."""
    return max(1, min(MAX_TASK_FLIGHTS, n_flights // (4 * max(1, n_threads))))


@contextmanager
def dask_client(workers: int = 2, scheduler: str | None = None) -> Iterator[Any]:
    """A ``dask.distributed.Client``: on an existing scheduler (``scheduler`` address, e.g.
    ``tcp://10.0.0.5:8786``) or on a new ``LocalCluster`` of ``workers`` processes with one
    thread each and the settings of :data:`QUIET_CLUSTER` (closed on exit)."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    if not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise CampaignError(f"workers: expected an integer >= 1, got {workers!r}")
    with dask.config.set(QUIET_CLUSTER), LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def fingerprint(campaign: Campaign) -> str:
    """SHA-256 over what decides the rows (bases, draws, grid, set, thresholds, seed, flights, engine)."""
    data = [[b.name, b.data] for b in campaign.bases], campaign.flights, campaign.seed, campaign.engine, \
        [[d.key, d.kind, list(d.args)] for d in campaign.draws], [[k, list(v)] for k, v in campaign.grid], \
        campaign.set, campaign.thresholds
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()


def run_campaign(campaign: Campaign, out_dir: str | os.PathLike, workers: int = 2, scheduler: str | None = None,
                 progress: bool = True, batch_rows: int = 50, batch_seconds: float = 2.0,
                 report: bool = True) -> pathlib.Path:
    """Validate every flight, fly those not yet in ``out_dir/flights.parquet`` on Dask (a few
    flights per task, :func:`flights_per_task`), append their rows in batches (``batch_rows`` rows
    or ``batch_seconds`` s, whichever comes first), then write ``out_dir/report.md``
    (``report``). Returns the dataset folder.

    Raises :class:`CampaignError` for a bad campaign (before any flight) or an ``out_dir`` that
    holds the results of a different campaign."""
    from tqdm import tqdm

    planned = plan_flights(campaign)
    out = pathlib.Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CampaignError(f"--out: {out} exists and is not a directory")
    digest = fingerprint(campaign)
    stamp = out / "campaign.sha256"
    if store.dataset_dir(out).exists() and stamp.is_file() and stamp.read_text().strip() != digest:
        raise CampaignError(f"--out: {out} holds the results of a different campaign; use another directory")
    out.mkdir(parents=True, exist_ok=True)
    stamp.write_text(digest + "\n")
    table_schema = store.schema(campaign)
    done = store.done_flights(out)
    todo = [p for p in planned if p.flight not in done]
    bar = tqdm(total=len(planned), initial=len(planned) - len(todo), unit="flight", desc=campaign.name,
               disable=not progress)
    try:
        if todo:
            from dask.distributed import as_completed

            with dask_client(workers, scheduler) as client:
                size = flights_per_task(len(todo), sum(client.nthreads().values()))
                futures = [client.submit(fly_batch, todo[i:i + size], campaign.thresholds, pure=False)
                           for i in range(0, len(todo), size)]
                batch: list[dict[str, Any]] = []
                last = time.monotonic()
                for _future, rows in as_completed(futures, with_results=True):
                    batch += rows
                    bar.update(len(rows))
                    if len(batch) >= batch_rows or time.monotonic() - last >= batch_seconds:
                        store.append_rows(out, batch, table_schema)
                        batch, last = [], time.monotonic()
                if batch:
                    store.append_rows(out, batch, table_schema)
    finally:
        bar.close()
    if report:
        from quadpath.campaign.report import write_report

        write_report(campaign, out)
    return store.dataset_dir(out)
