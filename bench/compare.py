"""Side-by-side on RotorPy: quadpath's observer-based path-following controller against
RotorPy's SE3Control tracking the same path timed at the same speed.

    python -m bench.compare            # `make compare`; writes docs/comparison.md,
                                                      # docs/comparison.json, docs/comparison_*.png
    python -m bench.compare --quick    # 6 s flights, for a smoke test

Setup (the same for both controllers): RotorPy 3.0.0 ``Multirotor`` with its Crazyflie parameters,
``control_abstraction="cmd_ctbm"``, ``aero=True`` (rotor drag and induced inflow: the wind acts),
first-order motor lag tau_m = 0.072 s, rotor speeds clipped to 0..2500 rad/s; RK45 step of
``DT`` = 2 ms, both controllers sampled every step (500 Hz). Start: at rest at the path's start
point, heading along the tangent. Reference speeds V* = 1 and 2 m/s (``SPEEDS``). SE3Control
follows :class:`quadpath.adapters.rotorpy.ArcLengthTrajectory` (sigma(t) = V* t, yaw along the
tangent); quadpath's controller measures position and yaw, and reads RotorPy's IMU (gyroscope,
accelerometer; RotorPy's default noise, seeded) for the attitude its mapping needs
(``attitude="imu"``). Paths: the built-in scenarios' figure-eight (radius of curvature down to
0.45 m: the tight turns) and Viviani curve (down to 0.89 m); the earlier gentle paths (circle,
helix, ellipse, a wide figure-eight) at 1.5 m/s stay selectable with ``--paths``/``--speeds``.

Metrics, from RotorPy's true state: closest-point distance to the path (dense search plus Newton,
independent of the controllers' own projection), along-path speed
``sigma' = |eta'| s'`` with ``s' = eta'.V / (|eta'|^2 - (P - eta).eta'')`` and its error against
V*, and the along-path position error ``sigma - V* t``. "all" is the whole flight from rest,
"settled" is ``t >= TRANSIENT``.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path as FsPath

import numpy as np
from quadpath.adapters.rotorpy.lag import lag_aware_choice, lag_growth_rate

ROOT = FsPath(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

SPEEDS = (1.0, 2.0)  # V*, m/s
DT = 0.002  # plant step and controller sample time, s
DURATION = 14.0  # s
TRANSIENT = 8.0  # s, start of the "settled" window (after quadpath's start transient)
STEP_WIND = (3.0, 0.0, 0.0)  # m/s, from t = STEP_TIME
STEP_TIME = 5.0
GUST_AMPLITUDE = (2.0, 1.0, 0.5)  # m/s
GUST_FREQUENCY = (0.5, 0.3, 0.2)  # Hz

PATH_NAMES = ("figure-eight", "viviani", "circle", "helix", "ellipse", "figure-eight-wide")
DEFAULT_PATHS = ("figure-eight", "viviani")
CONDITIONS = ("calm", "step wind", "sinusoidal gust")
DEFAULT_CONDITIONS = ("calm", "step wind")
CONTROLLERS = ("quadpath", "SE3Control")
ABLATIONS = ("quadpath-estimate", "quadpath-level")
"""quadpath with the attitude from the observer's estimates alone / Theta = (yaw, 0, 0), Theta' = 0."""
DIVERGED_DIST = 1.0  # m: a flight that gets this far from the path (settled) counts as diverged
SEED = 2026  # RotorPy's IMU noise


def make_path(name: str):
    """The paths: the scenarios' figure-eight 4 m x 2 m with altitude +-0.5 m (radius of
    curvature from 0.45 m at the lobes to infinity at the crossing) and Viviani curve a = 1 m
    (radius 0.89 m and up); circle R = 1.5 m; helix R = 1.5 m climbing 0.5 m per turn (3 turns);
    an ellipse 3 m x 2 m with altitude +-0.3 m (radius 1.33 to 4.5 m, an expression path) and a
    wide figure-eight 8 m x 3 m (radius 1.0 m and up)."""
    from quadpath.paths import Circle, FigureEight, Helix, Viviani

    if name == "circle":
        return Circle(1.5, center=(0.0, 0.0, 1.0))
    if name == "helix":
        return Helix(1.5, pitch=0.5, turns=3.0, center=(0.0, 0.0, 0.5))
    if name == "figure-eight":
        return FigureEight(a=2.0, b=2.0, height=0.5, center=(0.0, 0.0, 1.5))
    if name == "viviani":
        return Viviani(1.0, center=(0.0, 0.0, 2.5))
    if name == "figure-eight-wide":
        return FigureEight(a=4.0, b=3.0, height=0.5, center=(0.0, 0.0, 1.5))
    if name == "ellipse":
        from quadpath.paths.expression import ExpressionPath

        return ExpressionPath("3*cos(s)", "2*sin(s)", "1 + 0.3*sin(2*s)", (0.0, 2.0 * math.pi),
                              closed=True)
    raise ValueError(f"path: expected one of {PATH_NAMES}, got {name!r}")


class StepWind:
    """Wind (world frame, m/s) that is 0 before ``t0`` and ``vector`` from then on."""

    def __init__(self, t0: float, vector) -> None:
        self.t0 = float(t0)
        self.vector = np.asarray(vector, dtype=float)

    def update(self, t: float, position) -> np.ndarray:
        return self.vector.copy() if t >= self.t0 else np.zeros(3)


def make_wind(condition: str):
    from rotorpy.wind.default_winds import NoWind, SinusoidWind

    if condition == "calm":
        return NoWind()
    if condition == "step wind":
        return StepWind(STEP_TIME, STEP_WIND)
    if condition == "sinusoidal gust":
        return SinusoidWind(amplitudes=np.array(GUST_AMPLITUDE),
                            frequencies=np.array(GUST_FREQUENCY), phase=np.zeros(3))
    raise ValueError(f"condition: expected one of {CONDITIONS}, got {condition!r}")


# ------------------------------------------------------------------------------ metrics
def path_errors(path, t: np.ndarray, x: np.ndarray, v: np.ndarray, speed: float) -> dict:
    """dist (N,), sigma_dot (N,) and along-path position error sigma - V* t (N,), the truth
    columns of quadpath.results.truth (closest point searched afresh at every sample)."""
    from quadpath.results.truth import truth_columns

    cols = truth_columns(path, t, x, v, speed, samples=20000)
    return {"dist": cols["dist"], "sigma_dot": cols["sigma_dot"],
            "sigma_error": cols["sigma_error"]}


def summarize(t: np.ndarray, err: dict, speed: float, v_target: np.ndarray) -> dict:
    """Per window: distance, speed error against V*, along-path error, mean along-path speed and
    the smallest governed target speed (NaN for a controller without a governor)."""
    out = {}
    for window, mask in (("all", np.ones_like(t, dtype=bool)), ("settled", t >= TRANSIENT)):
        if not np.any(mask):  # the flight ended (diverged) before the window opened
            out[window] = dict.fromkeys(("max_dist", "rms_dist", "max_speed_error",
                                         "rms_speed_error", "max_along_error", "mean_speed",
                                         "min_v_target"), float("nan"))
            continue
        dist = err["dist"][mask]
        se = np.abs(err["sigma_dot"][mask] - speed)
        vt = v_target[mask]
        out[window] = {
            "max_dist": float(np.max(dist)),
            "rms_dist": float(np.sqrt(np.mean(dist**2))),
            "max_speed_error": float(np.max(se)),
            "rms_speed_error": float(np.sqrt(np.mean(se**2))),
            "max_along_error": float(np.max(np.abs(err["sigma_error"][mask]))),
            "mean_speed": float(np.mean(err["sigma_dot"][mask])),
            "min_v_target": float(np.min(vt)) if np.all(np.isfinite(vt)) else float("nan"),
        }
    return out


# ------------------------------------------------------------- gain choice under motor lag
MARGIN_LAMBDAS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5)
MARGIN_KS = (10.0, 20.0, 30.0, 40.0, 60.0, 80.0)


def margin_table(dt: float, tau: float) -> list[str]:
    lines = ["| lambda \\ k | " + " | ".join(f"{k:g}" for k in MARGIN_KS) + " |",
             "|---|" + "---:|" * len(MARGIN_KS)]
    for lam in MARGIN_LAMBDAS:
        cells = [f"{lag_growth_rate(lam, k, dt, tau):+.2f}" for k in MARGIN_KS]
        lines.append(f"| {lam:g} | " + " | ".join(cells) + " |")
    return lines


CHOICE_TAUS = (0.001, 0.02, 0.04, 0.05, 0.06, 0.072, 0.08, 0.09)


def choice_table(dt: float) -> list[str]:
    """The motor-lag-aware rule's choice per lag (lag_aware_choice)."""
    lines = ["| lag tau (s) | lambda | k | slowest-mode rate (1/s) |", "|---:|---:|---:|---:|"]
    for tau in CHOICE_TAUS:
        try:
            lam, k, rate = lag_aware_choice(tau, dt)
            lines.append(f"| {tau:g} | {lam:g} | {k:g} | {rate:+.2f} |")
        except ValueError:
            lines.append(f"| {tau:g} | none | none | - |")
    return lines


# ------------------------------------------------------------------------------- flights
def run_case(path_name: str, speed: float, condition: str, controller_name: str,
             duration: float) -> dict:
    """One flight; returns metrics and a decimated trace for the plots."""
    from quadpath.adapters import rotorpy as adapter
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.sensors.imu import Imu
    from rotorpy.vehicles.multirotor import Multirotor

    path = make_path(path_name)
    qp = adapter.crazyflie_params()
    traj = adapter.ArcLengthTrajectory(path, speed)
    f0 = traj.update(0.0)
    vehicle = Multirotor(qp, control_abstraction="cmd_ctbm", aero=True)
    imu = None
    if controller_name in ("quadpath",) + ABLATIONS:
        attitude = {"quadpath": "imu", "quadpath-estimate": "estimate",
                    "quadpath-level": "level"}[controller_name]
        controller = adapter.QuadpathController(path, speed, qp, DT,
                                                gains=adapter.crazyflie_gains(), attitude=attitude)
        if attitude == "imu":
            np.random.seed(SEED)  # RotorPy's Imu draws from numpy's global generator
            imu = Imu(sampling_rate=round(1.0 / DT))
    elif controller_name == "SE3Control":
        controller = SE3Control(qp)
    else:
        raise ValueError(f"controller: expected one of {CONTROLLERS + ABLATIONS}, "
                         f"got {controller_name!r}")
    cpu = time.process_time()
    out = adapter.fly(vehicle, controller, traj, make_wind(condition),
                      adapter.hover_state(f0["x"], f0["yaw"], qp), duration, DT, imu=imu)
    cpu = time.process_time() - cpu
    t = out["t"]
    err = path_errors(path, t, out["x"], out["v"], speed)
    metrics = summarize(t, err, speed, out["quadpath_v_target"])
    settled = metrics["settled"]["max_dist"]
    diverged = (out["status"] != "ok" or not err["dist"][-1] <= DIVERGED_DIST
                or (math.isfinite(settled) and settled > DIVERGED_DIST))
    res = {
        "path": path_name, "speed": speed, "condition": condition, "controller": controller_name,
        "status": out["status"], "diverged": bool(diverged), "flown_s": float(t[-1]),
        "cpu_s": cpu, "metrics": metrics,
        "imu_rejected": int(controller.filter.rejected)
        if getattr(controller, "filter", None) is not None else None,
        "max_rotor_speed": float(np.max(out["rotor_speeds"])),
        "saturated_fraction": float(np.mean(np.any(out["rotor_speeds"] >= 2499.0, axis=1)
                                            | np.any(out["rotor_speeds"] <= 1.0, axis=1))),
    }
    keep = slice(None, None, 10)
    res["trace"] = {"t": t[keep].tolist(), "x": out["x"][keep].tolist(),
                    "dist": err["dist"][keep].tolist(),
                    "sigma_dot": err["sigma_dot"][keep].tolist()}
    return res


def plot(results: list[dict], out_dir: FsPath) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    colors = {"quadpath": "tab:blue", "SE3Control": "tab:red", "quadpath-level": "tab:green",
              "quadpath-estimate": "tab:orange"}
    for path_name in [p for p in PATH_NAMES if any(r["path"] == p for r in results)]:
        path = make_path(path_name)
        a, b = path.s_range
        curve = path.jet(np.linspace(a, b, 2000))[:, 0, :]
        rows = sorted({(r["speed"], r["condition"]) for r in results if r["path"] == path_name},
                      key=lambda sc: (sc[0], CONDITIONS.index(sc[1])))
        fig, axes = plt.subplots(len(rows), 3, figsize=(15, 4.2 * len(rows)), squeeze=False)
        for row, (speed, condition) in enumerate(rows):
            ax_xy, ax_d, ax_v = axes[row]
            ax_xy.plot(curve[:, 0], curve[:, 1], "k-", lw=1, label="path")
            for r in results:
                if (r["path"], r["speed"], r["condition"]) != (path_name, speed, condition):
                    continue
                tr = r["trace"]
                x = np.asarray(tr["x"])
                c, lab = colors[r["controller"]], r["controller"]
                ax_xy.plot(x[:, 0], x[:, 1], color=c, lw=1, label=lab)
                ax_d.semilogy(tr["t"], np.maximum(tr["dist"], 1e-5), color=c, lw=1, label=lab)
                ax_v.plot(tr["t"], np.asarray(tr["sigma_dot"]) - speed, color=c, lw=1, label=lab)
            ax_xy.set_aspect("equal")
            span = np.ptp(curve[:, :2], axis=0).max()
            lo, hi = curve[:, :2].min(axis=0) - 0.3 * span, curve[:, :2].max(axis=0) + 0.3 * span
            ax_xy.set_xlim(lo[0], hi[0])
            ax_xy.set_ylim(lo[1], hi[1])
            ax_xy.set_title(f"{path_name}, {speed:g} m/s, {condition}: top view")
            ax_xy.set_xlabel("x (m)")
            ax_xy.set_ylabel("y (m)")
            ax_d.set_title("closest-point distance to the path")
            ax_d.set_xlabel("t (s)")
            ax_d.set_ylabel("dist (m)")
            ax_v.set_title("along-path speed error sigma' - V*")
            ax_v.set_xlabel("t (s)")
            ax_v.set_ylabel("m/s")
            ax_v.set_ylim(-0.5, 0.5)
            for ax in (ax_d, ax_v):
                ax.axvline(TRANSIENT, color="0.6", ls=":", lw=1)
                if condition == "step wind":
                    ax.axvline(STEP_TIME, color="0.3", ls="--", lw=1)
                ax.grid(True, alpha=0.3)
            ax_xy.legend(fontsize=8)
        fig.tight_layout()
        name = f"comparison_{path_name}.png"
        fig.savefig(out_dir / name, dpi=80)
        plt.close(fig)
        files.append(name)
    return files


# ---------------------------------------------------------------------------- report
DISCUSSION_START = "<!-- discussion: kept by bench/compare.py -->"
DISCUSSION_END = "<!-- /discussion -->"


def _fmt(v: float, unit: str) -> str:
    if unit == "mm":
        return f"{1000.0 * v:.1f}"
    return f"{v:.3f}"


def _target(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.2f}"


def _status(r: dict) -> str:
    if r["status"] != "ok":
        return f"{r['status']} at {r['flown_s']:.1f} s"
    return "diverged (left the path)" if r["diverged"] else "ok"


def target_rows(results: list[dict]) -> tuple[list[str], int, int]:
    """The RotorPy target per (path, speed, condition): no divergence, RMS distance (settled)
    <= SE3Control's in calm air and <= 1/3 of it in wind. Returns (table lines, met, total)."""
    by = {(r["path"], r["speed"], r["condition"], r["controller"]): r for r in results}
    lines = [("| path | V* (m/s) | condition | RMS quadpath (mm) | RMS SE3Control (mm) | ratio | "
              "target | met |"), "|---|---:|---|---:|---:|---:|---|---|"]
    met = total = 0
    for (p, v, c, k), a in by.items():
        b = by.get((p, v, c, "SE3Control"))
        if k != "quadpath" or b is None:
            continue
        limit = 1.0 if c == "calm" else 1.0 / 3.0
        ra, rb = a["metrics"]["settled"]["rms_dist"], b["metrics"]["settled"]["rms_dist"]
        ratio = ra / rb if a["status"] == "ok" and rb > 0 else float("nan")
        ok = (not a["diverged"]) and ratio <= limit
        total += 1
        met += ok
        why = "" if ok else (" (quadpath diverged)" if a["diverged"] else "")
        lines.append(f"| {p} | {v:g} | {c} | {1000 * ra:.1f} | {1000 * rb:.1f} | {ratio:.2f} | "
                     f"no divergence, ratio <= {'1' if limit == 1 else '1/3'} | "
                     f"{'yes' if ok else 'no'}{why} |")
    return lines, met, total


def write_report(results: list[dict], plots: list[str], out_dir: FsPath, command: str,
                 duration: float, versions: dict) -> None:
    lines = [
        "# quadpath vs RotorPy SE3Control on RotorPy's Crazyflie",
        "",
        "Generated by `" + command + "` (bench/compare.py; `make compare`). Versions: "
        + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        "",
        (f"Plant: RotorPy `Multirotor`, Crazyflie parameters, `cmd_ctbm`, aero=True, motor lag "
         f"0.072 s, RK45 step {1000 * DT:.0f} ms; both controllers at {1 / DT:.0f} Hz. Flights of "
         f"{duration:g} s from rest at the path start. Winds: step {STEP_WIND} m/s from "
         f"t = {STEP_TIME:g} s; sinusoidal gust amplitude {GUST_AMPLITUDE} m/s at {GUST_FREQUENCY} "
         "Hz (x, y, z). quadpath measures position and yaw and reads RotorPy's IMU (gyroscope; the "
         "accelerometer once, to level its attitude filter at the start; RotorPy's default IMU "
         f"noise, seed {SEED}); SE3Control reads RotorPy's full true state (position, velocity, "
         "attitude, body rates). Paths: figure-eight 4 m x 2 m (the scenario's; radius of "
         "curvature down to 0.45 m: tight turns), Viviani a = 1 m (down to 0.89 m)."),
        "",
        ("Distances in mm, speed errors in m/s. *settled* = t >= "
         f"{TRANSIENT:g} s; *all* includes the start from rest. "
         "along = max |sigma - V* t| (m), how far ahead of or behind the timed point. mean speed = "
         "mean sigma' (m/s), settled; min target = the smallest target speed quadpath's speed "
         "governor set, settled (m/s; SE3Control follows the timed point at V*). "
         f"*diverged*: RotorPy's safety exit, or more than {DIVERGED_DIST:g} m from the path "
         "once settled or at the end."),
        "",
        ("| path | V* | condition | controller | max dist all | max dist settled | RMS dist settled "
         "| max speed err settled | RMS speed err settled | along settled | mean speed | min target "
         "| status |"),
        "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        m_all, m = r["metrics"]["all"], r["metrics"]["settled"]
        lines.append(
            f"| {r['path']} | {r['speed']:g} | {r['condition']} | {r['controller']} | "
            f"{_fmt(m_all['max_dist'], 'mm')} | {_fmt(m['max_dist'], 'mm')} | "
            f"{_fmt(m['rms_dist'], 'mm')} | {_fmt(m['max_speed_error'], '')} | "
            f"{_fmt(m['rms_speed_error'], '')} | {_fmt(m['max_along_error'], '')} | "
            f"{m['mean_speed']:.2f} | {_target(m['min_v_target'])} | {_status(r)} |")
    rows, met, total = target_rows(results)
    lines += ["", "## Targets: no divergence; RMS distance <= SE3Control's (calm), <= 1/3 of it (wind)",
              "", *rows, "", f"Met: {met} of {total}.", ""]
    lines += [
        "## Gains: motor-lag-aware tuning",
        "",
        ("quadpath's default gains (all poles at -4, observer at -30) diverge on this plant. The "
         "unmodelled 72 ms motor lag is the reason: one channel (four integrators behind the lag, "
         "the observer step of docs/architecture.md, the sampled law) gives the slowest-mode rate "
         "below (1/s; positive = unstable) at dt = 2 ms "
         "(`quadpath.adapters.rotorpy.lag.lag_growth_rate`); for the defaults it is "
         f"{lag_growth_rate(4.0, 30.0, DT, 0.072):+.2f} 1/s, and "
         f"{lag_growth_rate(4.0, 30.0, DT, 0.001):+.2f} 1/s without the lag:"),
        "",
        *margin_table(DT, 0.072),
        "",
        ("The lag bounds lambda (about 1.75 rad/s), not k. The rule "
         "`quadpath.adapters.rotorpy.lag.lag_aware_choice` takes the largest lambda for which "
         "some k makes the slowest mode decay at least at lambda/2, with the smallest such k "
         "(candidates lambda 1..4, k 20..60); per lag at 500 Hz:"),
        "",
        *choice_table(DT),
        "",
        ("For the Crazyflie's 0.072 s it gives lambda = 1.5, k = 60 "
         "(`quadpath.adapters.rotorpy.crazyflie_gains()`, the gains flown here; a "
         "`[simulation] plant = \"rotorpy\"` scenario without poles/k gets the same). The poles at "
         "-1.5 rad/s make every transient slow (the start from rest takes most of the first 8 s). "
         "A model variant with first-order rotor lag derived by `make derive` was not built."),
        "",
        "Plots (top view, distance, speed error per speed and condition):",
        "",
    ]
    lines += [f"![{name}]({name})" for name in plots]
    lines += ["", "CPU time per flight (s, `time.process_time` of the flight loop): "
              + ", ".join(f"{r['path']}/{r['speed']:g}/{r['condition']}/{r['controller']} "
                          f"{r['cpu_s']:.0f}" for r in results), ""]
    old = (out_dir / "comparison.md").read_text() if (out_dir / "comparison.md").exists() else ""
    if DISCUSSION_START in old and DISCUSSION_END in old:
        discussion = old[old.index(DISCUSSION_START): old.index(DISCUSSION_END) + len(DISCUSSION_END)]
    else:
        discussion = DISCUSSION_START + "\n## What the numbers show\n\n(to be written)\n" + DISCUSSION_END
    (out_dir / "comparison.md").write_text("\n".join(lines) + "\n" + discussion + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 s flights (smoke test)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel worker processes (default 2)")
    ap.add_argument("--out", default=str(DOCS), help="output folder (default docs/)")
    ap.add_argument("--paths", default=",".join(DEFAULT_PATHS), help=f"any of {PATH_NAMES}")
    ap.add_argument("--speeds", default=",".join(f"{v:g}" for v in SPEEDS), help="V* values, m/s")
    ap.add_argument("--conditions", default=",".join(DEFAULT_CONDITIONS), help=f"any of {CONDITIONS}")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help=f"any of {CONTROLLERS + ABLATIONS}")
    args = ap.parse_args(argv)
    try:
        import rotorpy  # noqa: F401
    except ImportError:
        print("compare: rotorpy is not installed (pip install 'quadpath[rotorpy]')", file=sys.stderr)
        return 2
    from importlib.metadata import version

    from tqdm import tqdm

    duration = 6.0 if args.quick else DURATION
    out_dir = FsPath(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [p for p in args.paths.split(",") if p]
    conditions = [c for c in args.conditions.split(",") if c]
    try:
        speeds = [float(v) for v in args.speeds.split(",") if v]
        for p in paths:
            make_path(p)
        for c in conditions:
            make_wind(c)
    except ValueError as exc:
        print(f"compare: {exc}", file=sys.stderr)
        return 2
    controllers = [k for k in args.controllers.split(",") if k]
    for k in controllers:
        if k not in CONTROLLERS + ABLATIONS:
            print(f"compare: --controllers: unknown {k!r}, expected {CONTROLLERS + ABLATIONS}",
                  file=sys.stderr)
            return 2
    cases = [(p, v, c, k) for p in paths for v in speeds for c in conditions for k in controllers]
    results = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(run_case, p, v, c, k, duration) for p, v, c, k in cases]
        for fut in tqdm(as_completed(futures), total=len(futures), desc="flights", unit="flight"):
            results.append(fut.result())
    order = {case: i for i, case in enumerate(cases)}
    results.sort(key=lambda r: order[(r["path"], r["speed"], r["condition"], r["controller"])])
    plots = plot(results, out_dir)
    versions = {name: version(name) for name in ("rotorpy", "numpy", "scipy", "casadi")}
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "runtime", "generated",
                                "bench"], cwd=ROOT, check=True, capture_output=True,
                               text=True).stdout.strip()
        versions["quadpath"] = head + (" with uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        versions["quadpath"] = "unknown commit"
    command = shlex.join(["python", "-m", "bench.compare", *(sys.argv[1:] if argv is None else argv)])
    write_report(results, plots, out_dir, command, duration, versions)
    slim = [{k: v for k, v in r.items() if k != "trace"} for r in results]
    (out_dir / "comparison.json").write_text(json.dumps(
        {"speeds": speeds, "dt": DT, "duration": duration, "transient": TRANSIENT,
         "versions": versions, "results": slim}, indent=1) + "\n")
    for r in slim:
        m = r["metrics"]["settled"]
        print(f"{r['path']:>12} {r['speed']:g} {r['condition']:>15} {r['controller']:>17}: "
              f"max dist {1000 * m['max_dist']:9.1f} mm, rms {1000 * m['rms_dist']:9.1f} mm, "
              f"max speed err {m['max_speed_error']:.3f} m/s  [{_status(r)}]")
    print(f"wrote {out_dir / 'comparison.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
