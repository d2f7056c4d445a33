"""A measurement dropout swept over its start time: does the law get back to the path?

    python -m bench.dropout_sweep figure-eight                   # 3 s dropouts at t = 3..14 s, step 0.25 s
    python -m bench.dropout_sweep helix --engine c --times 6,8 --duration 2

Each flight is the shipped scenario with one ``[[faults]] type = "dropout"`` of ``--duration`` s at the
fault time, flown until 5 s after the gap's end plus 2 s. Per fault time: the worst true distance from
the path from 5 s after the gap's end (the fault matrix's "back within 2 cm within 5 s"), the distance at
the gap's end, the drift of the vehicle from the point the law dead-reckons during the gap (at the last
blind sample) and the degraded modes the controller reported. Exits 1 when a fault time fails.
"""

from __future__ import annotations

import argparse
import time
import tomllib

import numpy as np
from quadpath.scenario import build_path, example_scenario_paths, parse_scenario, run_scenario

BACK_WITHIN = 0.02
"""m: the fault matrix's bound 5 s after the fault's end."""


def fly(name: str, t_fault: float, duration: float = 3.0, engine: str = "python", speed: float | None = None):
    """One shipped scenario with a dropout at ``t_fault``; returns (flight, t_back)."""
    files = {p.stem: p for p in example_scenario_paths()}
    data = tomllib.loads(files[name].read_text())
    data["simulation"]["engine"] = engine
    if speed is not None:
        data["reference"]["speed"] = speed
    t_back = t_fault + duration + 5.0
    data["simulation"]["duration"] = t_back + 2.0
    objective = data.setdefault("objective", {})
    objective["transient"] = min(objective.get("transient", 5.0), t_back)
    data["faults"] = [{"type": "dropout", "time": t_fault, "duration": duration}]
    return run_scenario(parse_scenario(data, f"{name}.toml")), t_back


def measure(name: str, t_fault: float, duration: float = 3.0, engine: str = "python",
            speed: float | None = None) -> dict:
    """Figures of one flight (m, m/s), see the module docstring."""
    flight, t_back = fly(name, t_fault, duration, engine, speed)
    r = flight.result
    t = np.asarray(r["t"])
    dist = np.asarray(r["dist"])
    end = t_fault + duration
    i_end = min(int(np.searchsorted(t, end)), len(t) - 1)
    i_blind = max(i_end - 1, 0)
    path = build_path(flight.scenario.path)
    jet = path.jet(float(r["s_controller"][i_blind]))
    P = np.array([r["x"][i_blind], r["y"][i_blind], r["z"][i_blind]])
    return {"worst_after": float(np.max(dist[t >= t_back])), "dist_at_end": float(dist[i_end]),
            "drift": float(np.linalg.norm(P - jet[0])), "diverged": bool(flight.summary.get("diverged")),
            "degraded": {k: n for k, n in flight.summary["degraded"].items() if n}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="shipped scenario name (e.g. figure-eight, helix)")
    ap.add_argument("--engine", choices=("python", "c"), default="python")
    ap.add_argument("--duration", type=float, default=3.0, help="dropout length (s), default 3")
    ap.add_argument("--times", help="comma-separated fault times (s); default 3..14 step 0.25")
    ap.add_argument("--speed", type=float, help="override reference.speed (m/s)")
    args = ap.parse_args(argv)
    times = ([float(v) for v in args.times.split(",")] if args.times
             else [3.0 + 0.25 * i for i in range(45)])
    failed = 0
    for tf in times:
        c0 = time.process_time()
        m = measure(args.scenario, tf, args.duration, args.engine, args.speed)
        ok = m["worst_after"] <= BACK_WITHIN and not m["diverged"]
        failed += not ok
        print(f"{args.scenario} {args.engine} t = {tf:6.2f} s: worst after {100 * m['worst_after']:10.3f} cm"
              f"  at the gap's end {100 * m['dist_at_end']:8.2f} cm  drift {100 * m['drift']:8.2f} cm"
              f"  {'ok' if ok else 'FAIL'}{' diverged' if m['diverged'] else ''} {m['degraded']}"
              f"  cpu {time.process_time() - c0:.1f} s", flush=True)
    print(f"{args.scenario} ({args.engine}, {args.duration:g} s dropouts): {failed} of {len(times)} fault times fail"
          f" (worst distance > {100 * BACK_WITHIN:g} cm from 5 s after the gap, or diverged)")
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
