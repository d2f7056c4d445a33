"""Campaign throughput: the Monte Carlo campaign (scenarios/campaigns/monte-carlo.toml: every
built-in scenario, offset, mass, noise, step wind and gust) with N flights of 20 s on a
LocalCluster (target: 1000 flights in <= 60 s wall on 2 cores).

    python -m bench.bench_campaign --flights 1000 --workers 2 [--engine c]

Prints the wall time of the whole ``run_campaign`` call (validation of every flight, cluster
start, flights, Parquet rows; the report is skipped), flights per second, the CPU time of this
process (validation, scheduler, client, Parquet) and of the worker processes (ended children),
the median flight on a worker and the load average (other processes on the 2 cores slow every
wall figure down; the CPU times much less).
``--engine`` sets ``simulation.engine`` of every flight (as ``[campaign] engine`` does); without
it each base scenario's own engine flies.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import resource
import statistics
import tempfile
import time

from quadpath.campaign import load_campaign, run_campaign, store

CAMPAIGN = pathlib.Path(__file__).resolve().parent.parent / "scenarios" / "campaigns" / "monte-carlo.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=20.0, help="every flight's length, s")
    ap.add_argument("--engine", default=None, help="simulation.engine of every flight")
    args = ap.parse_args(argv)
    c = load_campaign(CAMPAIGN)
    c = dataclasses.replace(c, flights=args.flights, engine=args.engine,
                            set={**c.set, "simulation.duration": args.duration})
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as out:
        start, cpu = time.perf_counter(), time.process_time()
        run_campaign(c, out, workers=args.workers, progress=False, report=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        rows = store.read_rows(out).to_pylist()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    walls = [r["wall_s"] for r in rows]
    met = sum(bool(r["objective_5_met"]) for r in rows)
    errors = sum(r["error"] is not None for r in rows)
    print(f"{len(rows)} x {args.duration:g} s flights, {args.workers} workers, engine "
          f"{args.engine or 'of each scenario'}: {wall:.1f} s wall, {len(rows) / wall:.2f} flights/s; CPU: this "
          f"process {cpu:.1f} s, workers {children.ru_utime:.1f} s user + {children.ru_stime:.1f} s system; "
          f"median flight {statistics.median(walls):.3f} s on a worker; objective (5) met {met}, "
          f"errors {errors}; load average {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
