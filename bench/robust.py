"""Robust flight figures: faults in flight, model mismatch, speed and noise with the default
observer law, flown from the shipped scenarios with overrides (the rows of README "Robustness").

    python -m bench.robust                 # every group
    python -m bench.robust faults speed    # some of: faults mismatch speed noise noisy-mismatch sweep
    python -m bench.robust --engine c      # the C flight engine (needs the robust C controller)
    python -m bench.robust --no-inertia-estimate mismatch   # controller.inertia_estimate = false
    python -m bench.robust --engine c --k 20 noise          # controller.k = 20 (the observer gain)
    python -m bench.robust --engine c --a A1,..,A5 --gamma G1,..,G4 mismatch   # another a(p) and closed-loop polynomial
    python -m bench.robust --engine c noisy-mismatch        # inertia x0.5..x3 with 0.1-1 mm of noise, every scenario
    python -m bench.robust --engine c sweep                 # faults beyond the matrix (about 5000 flights)
    python -m bench.robust --engine c sweep --paths figure-eight --kinds restart,teleport --times 6,8

Per flight: objective (5) met, the worst distance (cm), speed error (% of V*, or of the governed
target where the governor lowered it) and yaw error (deg) after the transient, and the degraded
modes the controller reported. Fault rows: the worst true distance from 5 s after the fault's end
(the measured position's for a measurement offset) and the force range.

The sweep flies every fault kind of ``SWEEP_FAULTS`` at every fault time on every shipped observer
scenario, at its speed and at the higher speed of ``SWEEP_SPEEDS`` (open paths lengthened to last the
flight). Pass: within 2 cm of the path from 5 s after the fault's end to the end of the flight (2 s
later; the measured position for a measurement offset), forces in [0, Fmax]. (The summary's
``diverged`` is not used: a teleport may itself put the vehicle outside the tube of the path.) It
prints every failing flight, a table of failures per scenario, speed and fault kind, and exits 1 when
a flight fails.
"""

from __future__ import annotations

import argparse
import math
import time
import tomllib
from copy import deepcopy

import numpy as np
from quadpath.paths import project_points
from quadpath.scenario import example_scenario_paths, parse_scenario, run_scenario
from quadpath.scenario.run import SharedBuilds

SCENARIOS = {p.stem: p for p in example_scenario_paths()}
CONTROLLER: dict = {}  # [controller] overrides of every flight (--no-inertia-estimate, --k, --a, --gamma)


def fly(name: str, engine: str = "python", *, speed=None, duration=None, transient=None, path=None,
        faults=None, disturbances=None, shared=None):
    """One shipped scenario with overrides, flown by run_scenario (``shared``: SharedBuilds)."""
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
    return run_scenario(parse_scenario(data, f"{name}.toml"), shared=shared)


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


BACK_AFTER = 5.0
"""s after the fault's end from which the vehicle must be within BACK_WITHIN of the path."""
BACK_WITHIN = 0.02
"""m: the fault matrix's bound."""
STAY = 2.0
"""s flown after ``fault end + BACK_AFTER``."""


def fault_end(entry: dict) -> float:
    return entry["time"] + entry.get("duration", 0.0)


def recovery(flight, entry: dict) -> tuple[float, np.ndarray]:
    """Worst distance (m) from ``fault end + BACK_AFTER`` on (the measured position's for a
    measurement offset, the true one's otherwise) and the forces (n, 4)."""
    r = flight.result
    after = r["t"] >= fault_end(entry) + BACK_AFTER
    if entry["type"] == "measurement_offset":
        Pm = np.stack([r["x_meas"], r["y_meas"], r["z_meas"]], axis=1)[after]
        s, _ = project_points(flight.path, Pm, s_guess=r["s_controller"][after])
        dist = np.linalg.norm(Pm - flight.path.jet(s)[:, 0, :], axis=1)
    else:
        dist = r["dist"][after]
    return float(np.max(dist)), np.stack([r[f"F{i}"] for i in range(1, 5)], axis=1)


def faults(engine: str) -> None:
    print("faults at t = 8 s: worst distance from the fault's end + 5 s to the end (+ 2 s), forces")
    for name, speed in (("helix", 1.0), ("figure-eight", None)):
        for label, make in FAULTS.items():
            entry = make(8.0)
            flight = fly(name, engine, speed=speed, duration=fault_end(entry) + BACK_AFTER + STAY, faults=[entry])
            worst, F = recovery(flight, entry)
            degraded = {k: n for k, n in flight.summary["degraded"].items() if n}
            print(f"  {name:12s} {label:26s} {100 * worst:9.4f} cm  F in [{F.min():.3f}, {F.max():.3f}] N"
                  f" (Fmax {flight.rotor_max:.3f})  {degraded}", flush=True)


SWEEP_SPEEDS = {"circle": 3.0, "circle-disturbed": 2.0, "default": 3.0, "figure-eight": 1.0, "helix": 3.0,
                "line": 3.0, "parametric": 3.0, "spline": 3.0, "surface": 3.0, "viviani": 2.0}
"""A higher speed than the scenario's at which its calm flight meets objective (5) (measured, C engine,
20 s, transient 10 s; circle-disturbed misses at 3 m/s, the Viviani curve is governed at 3 m/s)."""

SWEEP_TIMES = tuple(float(t) for t in range(3, 15))
"""Fault times (s)."""

TELEPORTS = {"in": "inward (principal normal)", "out": "outward", "up": "+z", "down": "-z"}


def _teleport(direction: str, size: float):
    def make(t, n):
        d = {"in": n, "out": -n, "up": np.array([0.0, 0.0, 1.0]), "down": np.array([0.0, 0.0, -1.0])}[direction]
        return {"type": "teleport", "time": t, "offset": [float(v) for v in size * d]}
    return make


SWEEP_FAULTS = {
    **{f"teleport {d} {a:g} m": _teleport(d, a) for d in TELEPORTS for a in (0.3, 0.6, 1.0)},
    "outlier 1 km": lambda t, n: {"type": "outlier", "time": t, "offset": [1000.0, 0.0, 0.0]},
    **{f"dropout {d:g} s": (lambda t, n, d=d: {"type": "dropout", "time": t, "duration": d}) for d in (1.0, 2.0, 3.0)},
    "clock step +1 s": lambda t, n: {"type": "clock_step", "time": t, "step": 1.0},
    "clock step -1 s": lambda t, n: {"type": "clock_step", "time": t, "step": -1.0},
    "clock freeze 0.2 s": lambda t, n: {"type": "clock_freeze", "time": t, "duration": 0.2},
    "restart": lambda t, n: {"type": "restart", "time": t},
    "offset 0.5 m": lambda t, n: {"type": "measurement_offset", "time": t, "offset": [0.5, 0.0, 0.0]},
}
"""Fault kinds of the sweep: ``make(time, n)`` with ``n`` the path's principal normal (unit, towards
the centre of curvature; a horizontal normal on a straight path) where the calm flight is at ``time``."""


def _long_enough(name: str, speed: float, duration: float) -> dict:
    """[path] overrides so an open path lasts ``duration`` s at ``speed`` (the same curve, longer)."""
    data = tomllib.loads(SCENARIOS[name].read_text())["path"]
    need = speed * (duration + 2.0)
    if data["type"] == "helix":
        turn = math.hypot(2 * math.pi * data["radius"], data.get("pitch", 0.0))
        return {"turns": max(data["turns"], math.ceil(need / turn))}
    if data["type"] == "line":
        a, b = np.array(data["start"]), np.array(data["end"])
        k = max(1.0, math.ceil(need / np.linalg.norm(b - a)))
        return {"end": [float(v) for v in a + k * (b - a)]}
    return {}


def _normals(flight, times) -> dict[float, np.ndarray]:
    """Principal normal of the path where the calm flight's controller is at each time."""
    r = flight.result
    out = {}
    for t in times:
        i = min(int(np.searchsorted(r["t"], t)), len(r["t"]) - 1)
        jet = flight.path.jet(float(r["s_controller"][i]))
        T = jet[1] / np.linalg.norm(jet[1])
        n = jet[2] - np.dot(jet[2], T) * T
        if np.linalg.norm(n) < 1e-9 * np.dot(jet[1], jet[1]):
            n = np.array([-T[1], T[0], 0.0])
        out[t] = n / np.linalg.norm(n)
    return out


def _observer_scenarios() -> list[str]:
    return [n for n in SCENARIOS if tomllib.loads(SCENARIOS[n].read_text())["controller"]["type"] == "observer"]


def sweep(engine: str, names=None, kinds=None, times=SWEEP_TIMES, speeds=("scenario", "high")) -> int:
    """The fault sweep (module docstring); returns the number of failing flights."""
    names = names or _observer_scenarios()
    kinds = kinds or list(SWEEP_FAULTS)
    longest = max(times) + max(fault_end(SWEEP_FAULTS[k](0.0, np.zeros(3))) for k in kinds) + BACK_AFTER + STAY
    table: dict[tuple[str, float, str], list[float]] = {}
    n_flights = n_failed = 0
    c0 = time.process_time()
    print(f"fault sweep ({engine} engine): {len(names)} scenarios x {len(speeds)} speeds x {len(kinds)} faults"
          f" x {len(times)} times; pass: within {100 * BACK_WITHIN:g} cm {BACK_AFTER:g} s after the fault's end"
          f" for {STAY:g} s, not diverged, forces in [0, Fmax]", flush=True)
    for name in names:
        for which in speeds:
            speed = SWEEP_SPEEDS[name] if which == "high" else tomllib.loads(SCENARIOS[name].read_text())[
                "reference"]["speed"]
            path = _long_enough(name, speed, longest)
            shared = SharedBuilds()
            calm = fly(name, engine, speed=speed, duration=longest, path=path, shared=shared)
            normals = _normals(calm, times)
            for kind in kinds:
                failed = table.setdefault((name, speed, kind), [])
                for t in times:
                    entry = SWEEP_FAULTS[kind](t, normals[t])
                    flight = fly(name, engine, speed=speed, duration=fault_end(entry) + BACK_AFTER + STAY,
                                 path=path, faults=[entry], shared=shared)
                    worst, F = recovery(flight, entry)
                    # a teleport may itself put the vehicle outside the tube (summary "diverged"): judged
                    # by the recovery, the vehicle diverged when it is not back within 1 m or not finite
                    diverged = not worst <= 1.0
                    forces_ok = bool(np.all(np.isfinite(F)) and F.min() >= 0.0 and F.max() <= flight.rotor_max)
                    n_flights += 1
                    if worst <= BACK_WITHIN and not diverged and forces_ok:
                        continue
                    n_failed += 1
                    failed.append(t)
                    degraded = {k: n for k, n in flight.summary["degraded"].items() if n}
                    print(f"  FAIL {name} {speed:g} m/s {kind} at {t:g} s: worst {100 * worst:.3g} cm"
                          f"{' diverged' if diverged else ''}{'' if forces_ok else ' forces out of range'}"
                          f" {degraded} {flight.summary['diverged_reason']}", flush=True)
    print(f"{n_failed} of {n_flights} flights fail (cpu {time.process_time() - c0:.0f} s)")
    print("| scenario | speed (m/s) | fault | failing fault times (s) |\n|---|---|---|---|")
    for (name, speed, kind), failed in table.items():
        if failed:
            print(f"| {name} | {speed:g} | {kind} | {', '.join(f'{t:g}' for t in failed)} |")
    return n_failed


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


def noisy_mismatch(engine: str) -> None:
    """Inertia x0.5, x2, x3 with measurement noise on every shipped observer scenario (the inertia
    estimate's band-pass and split gate, docs/robustness.md)."""
    print("inertia mismatch with noise on position and yaw, every observer scenario, 20 s, transient 10 s")
    outcomes: dict[float, list[tuple[bool, bool]]] = {}
    for name in _observer_scenarios():
        for n in (1e-4, 5e-4, 1e-3):
            for v in (-0.5, 1.0, 2.0):
                flight = fly(name, engine, duration=20.0, disturbances={"inertia_mismatch": v, "noise_position": n,
                                                                         "noise_yaw": n})
                outcomes.setdefault(n, []).append((flight.summary["objective_5_met"], flight.summary["diverged"]))
                print(" ", _row(f"{name} x{1 + v:g} noise {1e3 * n:g} mm", flight), flush=True)
    for n, rows in outcomes.items():
        print(f"noise {1e3 * n:g} mm: objective (5) met in {sum(m for m, _ in rows)} of {len(rows)},"
              f" diverged {sum(d for _, d in rows)}")


GROUPS = {"faults": faults, "mismatch": mismatch, "speed": speed, "noise": noise, "noisy-mismatch": noisy_mismatch,
          "sweep": sweep}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help=f"some of {', '.join(GROUPS)} (default: all)")
    parser.add_argument("--engine", choices=("python", "c"), default="python")
    parser.add_argument("--no-inertia-estimate", action="store_true",
                        help="fly with controller.inertia_estimate = false (mismatch drops inertia x0.5, x2, x3)")
    parser.add_argument("--k", type=float, help="fly with controller.k = K (the observer gain; default: the scenario's)")
    parser.add_argument("--a", help="fly with controller.a = A1,...,A5 (the observer polynomial; with --k and --gamma:"
                        " a retuned law, docs/robustness.md)")
    parser.add_argument("--gamma", help="fly with controller.gamma = G1,...,G4 (the closed-loop polynomial)")
    parser.add_argument("--paths", help="sweep: comma-separated scenario names (default: every observer scenario)")
    parser.add_argument("--kinds", help="sweep: comma-separated prefixes of the fault kinds (default: all)")
    parser.add_argument("--times", help="sweep: comma-separated fault times in s (default 3..14 step 1)")
    parser.add_argument("--speeds", default="scenario,high", help="sweep: scenario, high or both (default)")
    args = parser.parse_args(argv)
    if args.no_inertia_estimate:
        CONTROLLER["inertia_estimate"] = False
    if args.k is not None:
        CONTROLLER["k"] = args.k
    for name, size in (("a", 5), ("gamma", 4)):
        text = getattr(args, name)
        if text is None:
            continue
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            values = []
        if len(values) != size or not all(math.isfinite(v) and v > 0 for v in values):
            parser.error(f"--{name}: expected {size} positive numbers separated by commas, got {text!r}")
        CONTROLLER[name] = values
    unknown = sorted(set(args.groups) - set(GROUPS))
    if unknown:
        parser.error(f"groups: unknown {', '.join(unknown)}; expected some of {', '.join(GROUPS)}")
    failed = 0
    for group in args.groups or GROUPS:
        if group != "sweep":
            GROUPS[group](args.engine)
            continue
        kinds = None
        if args.kinds:
            prefixes = args.kinds.split(",")
            kinds = [k for k in SWEEP_FAULTS if any(k.startswith(p) for p in prefixes)]
            if not kinds:
                parser.error(f"--kinds: no fault kind starts with {args.kinds!r}; kinds: {', '.join(SWEEP_FAULTS)}")
        names = args.paths.split(",") if args.paths else None
        unknown = sorted(set(names or ()) - set(SWEEP_SPEEDS))
        if unknown:
            parser.error(f"--paths: unknown {', '.join(unknown)}; expected some of {', '.join(SWEEP_SPEEDS)}")
        times = tuple(float(v) for v in args.times.split(",")) if args.times else SWEEP_TIMES
        failed += sweep(args.engine, names, kinds, times, tuple(args.speeds.split(",")))
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
