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


def fly(planned: PlannedFlight, thresholds: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Fly one planned flight; returns its Parquet row. A flight that raises is a row with its
    ``error`` (the exception's one-line message), ``objective_5_met`` false and null metrics."""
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
        for name, th in thresholds.items():
            row[f"{name}_met"] = bool(summarize(flight.result, transient=scenario.objective.transient, **th)
                                      ["objective_5_met"])
    except Exception as exc:  # noqa: BLE001 - a failed flight is a result of the campaign
        text = str(exc).splitlines()[0] if str(exc) else ""
        row["error"] = f"{type(exc).__name__}: {text}"
        row["objective_5_met"] = False
        for name in thresholds:
            row[f"{name}_met"] = False
    row["wall_s"] = time.perf_counter() - start
    return row


@contextmanager
def dask_client(workers: int = 2, scheduler: str | None = None) -> Iterator[Any]:
    """A ``dask.distributed.Client``: on an existing scheduler (``scheduler`` address, e.g.
    ``tcp://10.0.0.5:8786``) or on a new ``LocalCluster`` of ``workers`` processes with one
    thread each (closed on exit)."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    if not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise CampaignError(f"workers: expected an integer >= 1, got {workers!r}")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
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
    """Validate every flight, fly those not yet in ``out_dir/flights.parquet`` on Dask, append
    their rows in batches (``batch_rows`` rows or ``batch_seconds`` s, whichever comes first),
    then write ``out_dir/report.md`` (``report``). Returns the dataset folder.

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
                futures = [client.submit(fly, p, campaign.thresholds, pure=False) for p in todo]
                batch: list[dict[str, Any]] = []
                last = time.monotonic()
                for _future, row in as_completed(futures, with_results=True):
                    batch.append(row)
                    bar.update(1)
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
