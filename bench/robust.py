"""Robust flight figures: faults in flight, model mismatch, speed and noise with the default
observer law, flown from the shipped scenarios with overrides (the rows of README "Robustness").

    python -m bench.robust                 # every group
    python -m bench.robust faults speed    # some of: faults mismatch speed noise
    python -m bench.robust --engine c      # the C flight engine (needs the robust C controller)
    python -m bench.robust --no-inertia-estimate mismatch   # controller.inertia_estimate = false

Per flight: objective (5) met, the worst distance (cm), speed error (% of V*, or of the governed
target where the governor lowered it) and yaw error (deg) after the transient, and the degraded
modes the controller reported. Fault rows: the worst true distance from 5 s after the fault's end
(the measured position's for a measurement offset) and the force range.
"""

from __future__ import annotations

import argparse
import math
import tomllib
from copy import deepcopy

import numpy as np
from quadpath.paths import project_points
from quadpath.scenario import example_scenario_paths, parse_scenario, run_scenario

SCENARIOS = {p.stem: p for p in example_scenario_paths()}
CONTROLLER: dict = {}  # [controller] overrides of every flight (--no-inertia-estimate)


def fly(name: str, engine: str = "python", *, speed=None, duration=None, transient=None, path=None,
        faults=None, disturbances=None):
    """One shipped scenario with overrides, flown by run_scenario."""
    data = deepcopy(tomllib.loads(SCENARIOS[name].read_text()))
    if speed is not None:
        data["reference"]["speed"] = speed
    if duration is not None:
        data["simulation"]["duration"] = duration
        data.setdefault("objective", {})["transient"] = transient if transient is not None else duration / 2
    data["simulation"]["engine"] = engine
    data["path"].update(path or {})
    data.setdefault("disturbances", {}).update(disturbances or {})
    data.setdefault("controller", {}).update(CONTROLLER)
    if faults:
        data["faults"] = faults
    return run_scenario(parse_scenario(data, f"{name}.toml"))


def _row(label: str, flight) -> str:
    s = flight.summary
    v = flight.scenario.reference.speed
    degraded = {k: n for k, n in s["degraded"].items() if n}
    gov = s["governor"]
    extra = f" governed {100 * gov['active_fraction']:.0f} % (min {gov['min_target_speed']:.2f} m/s)" \
        if gov["active_fraction"] else ""
    if "inertia_estimate" in flight.result.meta:
        extra += f" beta {flight.result.meta['inertia_estimate']['beta']:.3f}"
    return (f"{label:34s} (5) {'met ' if s['objective_5_met'] else 'MISS'} dist {100 * s['max_dist_after_transient']:8.3f} cm"
            f"  speed {100 * s['max_speed_error_after_transient'] / v:7.3f} %"
            f"  yaw {math.degrees(s['max_yaw_error_after_transient']):6.3f} deg"
            f"  max dist {s['max_dist']:.3g} m{extra} {degraded or ''}")


FAULTS = {
    "teleport 1 m": lambda t: {"type": "teleport", "time": t, "offset": [1.0, 0.0, 0.0]},
    "outlier 1 km": lambda t: {"type": "outlier", "time": t, "offset": [1000.0, 0.0, 0.0]},
    "dropout 3 s": lambda t: {"type": "dropout", "time": t, "duration": 3.0},
    "clock step +1 s": lambda t: {"type": "clock_step", "time": t, "step": 1.0},
    "clock step -1 s": lambda t: {"type": "clock_step", "time": t, "step": -1.0},
    "clock freeze 200 ms": lambda t: {"type": "clock_freeze", "time": t, "duration": 0.2},
    "restart": lambda t: {"type": "restart", "time": t},
    "measurement offset 0.5 m": lambda t: {"type": "measurement_offset", "time": t, "offset": [0.5, 0.0, 0.0]},
}


def faults(engine: str) -> None:
    print("faults at t = 8 s: worst distance from the fault's end + 5 s to the end (+ 2 s), forces")
    for name, speed in (("helix", 1.0), ("figure-eight", None)):
        for label, make in FAULTS.items():
            entry = make(8.0)
            t_back = entry["time"] + entry.get("duration", 0.0) + 5.0
            flight = fly(name, engine, speed=speed, duration=t_back + 2.0, faults=[entry])
            r = flight.result
            after = r["t"] >= t_back
            if entry["type"] == "measurement_offset":
                Pm = np.stack([r["x_meas"], r["y_meas"], r["z_meas"]], axis=1)[after]
                s, _ = project_points(flight.path, Pm, s_guess=r["s_controller"][after])
                dist = np.linalg.norm(Pm - flight.path.jet(s)[:, 0, :], axis=1)
            else:
                dist = r["dist"][after]
            F = np.stack([r[f"F{i}"] for i in range(1, 5)], axis=1)
            degraded = {k: n for k, n in flight.summary["degraded"].items() if n}
            print(f"  {name:12s} {label:26s} {100 * np.max(dist):9.4f} cm  F in [{F.min():.3f}, {F.max():.3f}] N"
                  f" (Fmax {flight.rotor_max:.3f})  {degraded}", flush=True)


def mismatch(engine: str) -> None:
    print("model mismatch (plant = (1 + mismatch) x model), 20 s, transient 10 s")
    inertia = (-0.4, 0.5, -0.45, 0.7) + ((-0.5, 1.0, 2.0) if CONTROLLER.get("inertia_estimate", True) else ())
    for name in ("circle", "helix", "figure-eight"):
        for key, values in (("mass_mismatch", (-0.4, 0.4)), ("inertia_mismatch", inertia)):
            for v in values:
                print(" ", _row(f"{name} {key} {v:+.2f}", fly(name, engine, disturbances={key: v})), flush=True)


def speed(engine: str) -> None:
    print("speed, calm (helix: 6 or 12 turns so the path is long enough)")
    for name, v, path in (("circle", 2.5, {}), ("circle", 3.0, {}), ("circle", 4.0, {}), ("circle", 6.0, {}),
                          ("helix", 3.0, {"turns": 6.0}), ("helix", 6.0, {"turns": 12.0}),
                          ("figure-eight", 0.6, {}), ("figure-eight", 0.8, {}), ("figure-eight", 1.0, {}),
                          ("figure-eight", 1.5, {}), ("figure-eight", 2.0, {}), ("figure-eight", 2.5, {})):
        print(" ", _row(f"{name} {v} m/s", fly(name, engine, speed=v, duration=20.0, transient=10.0, path=path)),
              flush=True)


def noise(engine: str) -> None:
    print("noise 1 mm / 1 mrad at the scenario speeds")
    for name in ("circle", "helix", "figure-eight"):
        print(" ", _row(f"{name}", fly(name, engine, disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3})),
              flush=True)


GROUPS = {"faults": faults, "mismatch": mismatch, "speed": speed, "noise": noise}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help=f"some of {', '.join(GROUPS)} (default: all)")
    parser.add_argument("--engine", choices=("python", "c"), default="python")
    parser.add_argument("--no-inertia-estimate", action="store_true",
                        help="fly with controller.inertia_estimate = false (mismatch drops inertia x0.5, x2, x3)")
    args = parser.parse_args(argv)
    if args.no_inertia_estimate:
        CONTROLLER["inertia_estimate"] = False
    unknown = sorted(set(args.groups) - set(GROUPS))
    if unknown:
        parser.error(f"groups: unknown {', '.join(unknown)}; expected some of {', '.join(GROUPS)}")
    for group in args.groups or GROUPS:
        GROUPS[group](args.engine)


if __name__ == "__main__":
    main()
