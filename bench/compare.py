"""Side-by-side on RotorPy (issue 5): quadpath's observer-based path-following controller against
RotorPy's SE3Control tracking the same path timed at the same speed.

    python -m bench.compare            # `make compare`; writes docs/comparison.md,
                                                      # docs/comparison.json, docs/comparison_*.png
    python -m bench.compare --quick    # 6 s flights, for a smoke test

Setup (the same for both controllers): RotorPy 3.0.0 ``Multirotor`` with its Crazyflie parameters,
``control_abstraction="cmd_ctbm"``, ``aero=True`` (rotor drag and induced inflow: the wind acts),
first-order motor lag tau_m = 0.072 s, rotor speeds clipped to 0..2500 rad/s; RK45 step of
``DT`` = 2 ms, both controllers sampled every step (500 Hz). Start: at rest at the path's start
point, heading along the tangent. Reference speed V* = 1.5 m/s. SE3Control follows
:class:`quadpath.adapters.rotorpy.ArcLengthTrajectory` (sigma(t) = V* t, yaw along the tangent);
quadpath's controller measures position and yaw only.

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

ROOT = FsPath(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

SPEED = 1.5  # V*, m/s
DT = 0.002  # plant step and controller sample time, s
DURATION = 18.0  # s
TRANSIENT = 8.0  # s, start of the "settled" window (after quadpath's start transient)
STEP_WIND = (2.5, 0.0, 0.0)  # m/s, from t = STEP_TIME
STEP_TIME = 5.0
GUST_AMPLITUDE = (2.0, 1.0, 0.5)  # m/s
GUST_FREQUENCY = (0.5, 0.3, 0.2)  # Hz

PATH_NAMES = ("circle", "helix", "ellipse", "figure-eight")
CONDITIONS = ("calm", "step wind", "sinusoidal gust")
CONTROLLERS = ("quadpath", "SE3Control")
ABLATIONS = ("quadpath-level",)  # quadpath with Theta = (yaw, 0, 0), Theta' = 0 in the mapping


def make_path(name: str):
    """The paths: circle R = 1.5 m; helix R = 1.5 m climbing 0.5 m per turn (3 turns); two of
    varying curvature: an ellipse 3 m x 2 m with altitude +-0.3 m (radius of curvature 1.33 to
    4.5 m, an expression path) and a 3D figure-eight 8 m x 3 m with altitude +-0.5 m (radius from
    1.0 m at the lobes to infinity at the crossing, where the curvature changes sign)."""
    from quadpath.paths import Circle, FigureEight, Helix

    if name == "circle":
        return Circle(1.5, center=(0.0, 0.0, 1.0))
    if name == "helix":
        return Helix(1.5, pitch=0.5, turns=3.0, center=(0.0, 0.0, 0.5))
    if name == "figure-eight":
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


def summarize(t: np.ndarray, err: dict, speed: float) -> dict:
    out = {}
    for window, mask in (("all", np.ones_like(t, dtype=bool)), ("settled", t >= TRANSIENT)):
        if not np.any(mask):  # the flight ended (diverged) before the window opened
            out[window] = dict.fromkeys(("max_dist", "rms_dist", "max_speed_error",
                                         "rms_speed_error", "max_along_error"), float("nan"))
            continue
        dist = err["dist"][mask]
        se = np.abs(err["sigma_dot"][mask] - speed)
        out[window] = {
            "max_dist": float(np.max(dist)),
            "rms_dist": float(np.sqrt(np.mean(dist**2))),
            "max_speed_error": float(np.max(se)),
            "rms_speed_error": float(np.sqrt(np.mean(se**2))),
            "max_along_error": float(np.max(np.abs(err["sigma_error"][mask]))),
        }
    return out


# ------------------------------------------------------------- gain choice under motor lag
def lag_growth_rate(lam: float, k: float, dt: float, tau: float) -> float:
    """Slowest-mode rate (1/s, > 0 unstable) of one channel of the sampled loop with a motor lag.

    Plant: four integrators behind a first-order lag ``1/(tau p + 1)`` (the nominal b = b0 = 1),
    input held over each sample; controller: quadpath's observer step (docs/architecture.md
    steps 6-9: first-order hold on the measurement, ``(p+1)^5`` scaled by k) and
    ``U = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4`` with poles at -lam. The loop state is
    (plant 5, observer 5, y_prev, bu_prev); returns ``log(spectral radius) / dt``.
    """
    from quadpath.control.observer import discretize_foh
    from quadpath.control.tuning import gamma_from_poles, observer_coefficients
    from scipy.linalg import expm

    g1, g2, g3, g4 = gamma_from_poles(lam=lam)
    Ad, By0, By1, Bu = discretize_foh(observer_coefficients(), k, dt)
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 2] = A[2, 3] = A[3, 4] = 1.0
    A[4, 4] = -1.0 / tau
    big = np.zeros((6, 6))
    big[:5, :5] = A * dt
    big[4, 5] = dt / tau
    E = expm(big)
    Phi, Gam = E[:5, :5], E[:5, 5]

    def step(state: np.ndarray) -> np.ndarray:
        x, z, y_prev, bu_prev = state[0:5], state[5:10], state[10], state[11]
        y = x[0]
        z = Ad @ z + By0 * y_prev + By1 * y + Bu * bu_prev
        u = -z[4] - g1 * y - g2 * z[1] - g3 * z[2] - g4 * z[3]
        return np.concatenate((Phi @ x + Gam * u, z, [y, u]))

    cl = np.column_stack([step(e) for e in np.eye(12)])
    return float(np.log(np.max(np.abs(np.linalg.eigvals(cl)))) / dt)


MARGIN_LAMBDAS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5)
MARGIN_KS = (10.0, 20.0, 30.0, 40.0, 60.0, 80.0)


def margin_table(dt: float, tau: float) -> list[str]:
    lines = ["| lambda \\ k | " + " | ".join(f"{k:g}" for k in MARGIN_KS) + " |",
             "|---|" + "---:|" * len(MARGIN_KS)]
    for lam in MARGIN_LAMBDAS:
        cells = [f"{lag_growth_rate(lam, k, dt, tau):+.2f}" for k in MARGIN_KS]
        lines.append(f"| {lam:g} | " + " | ".join(cells) + " |")
    return lines


# ------------------------------------------------------------------------------- flights
def run_case(path_name: str, condition: str, controller_name: str, duration: float) -> dict:
    """One flight; returns metrics and a decimated trace for the plots."""
    from quadpath.adapters import rotorpy as adapter
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    path = make_path(path_name)
    qp = adapter.crazyflie_params()
    traj = adapter.ArcLengthTrajectory(path, SPEED)
    f0 = traj.update(0.0)
    vehicle = Multirotor(qp, control_abstraction="cmd_ctbm", aero=True)
    if controller_name in ("quadpath", "quadpath-level"):
        controller = adapter.QuadpathController(
            path, SPEED, qp, DT, gains=adapter.crazyflie_gains(),
            attitude="level" if controller_name == "quadpath-level" else "estimate")
    elif controller_name == "SE3Control":
        controller = SE3Control(qp)
    else:
        raise ValueError(f"controller: expected one of {CONTROLLERS + ABLATIONS}, "
                         f"got {controller_name!r}")
    wall = time.perf_counter()
    out = adapter.fly(vehicle, controller, traj, make_wind(condition),
                      adapter.hover_state(f0["x"], f0["yaw"], qp), duration, DT)
    wall = time.perf_counter() - wall
    t = out["t"]
    err = path_errors(path, t, out["x"], out["v"], SPEED)
    res = {
        "path": path_name, "condition": condition, "controller": controller_name,
        "status": out["status"], "flown_s": float(t[-1]), "wall_s": wall,
        "metrics": summarize(t, err, SPEED),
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
    colors = {"quadpath": "tab:blue", "SE3Control": "tab:red", "quadpath-level": "tab:green"}
    for path_name in [p for p in PATH_NAMES if any(r["path"] == p for r in results)]:
        path = make_path(path_name)
        a, b = path.s_range
        curve = path.jet(np.linspace(a, b, 2000))[:, 0, :]
        fig, axes = plt.subplots(len(CONDITIONS), 3, figsize=(15, 4.2 * len(CONDITIONS)))
        for row, condition in enumerate(CONDITIONS):
            ax_xy, ax_d, ax_v = axes[row]
            ax_xy.plot(curve[:, 0], curve[:, 1], "k-", lw=1, label="path")
            for r in results:
                if r["path"] != path_name or r["condition"] != condition:
                    continue
                tr = r["trace"]
                x = np.asarray(tr["x"])
                c, lab = colors[r["controller"]], r["controller"]
                ax_xy.plot(x[:, 0], x[:, 1], color=c, lw=1, label=lab)
                ax_d.semilogy(tr["t"], np.maximum(tr["dist"], 1e-5), color=c, lw=1, label=lab)
                ax_v.plot(tr["t"], np.asarray(tr["sigma_dot"]) - SPEED, color=c, lw=1, label=lab)
            ax_xy.set_aspect("equal")
            ax_xy.set_title(f"{path_name}, {condition}: top view")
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


def write_report(results: list[dict], plots: list[str], out_dir: FsPath, command: str,
                 duration: float, versions: dict) -> None:
    by = {(r["path"], r["condition"], r["controller"]): r for r in results}
    lines = [
        "# quadpath vs RotorPy SE3Control on RotorPy's Crazyflie",
        "",
        "Generated by `" + command + "` (bench/compare.py; `make compare`). Versions: "
        + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        "",
        (f"Plant: RotorPy `Multirotor`, Crazyflie parameters, `cmd_ctbm`, aero=True, motor lag "
        f"0.072 s, RK45 step {1000 * DT:.0f} ms; both controllers at {1 / DT:.0f} Hz. Flights of "
        f"{duration:g} s from rest at the path start, V* = {SPEED} m/s. Winds: step "
        f"{STEP_WIND} m/s from t = {STEP_TIME:g} s; sinusoidal gust amplitude {GUST_AMPLITUDE} m/s "
        f"at {GUST_FREQUENCY} Hz (x, y, z). quadpath measures position and yaw only; SE3Control "
        "reads RotorPy's full true state (position, velocity, attitude, body rates)."),
        "",
        ("Distances in mm, speed errors in m/s. *settled* = t >= "
        f"{TRANSIENT:g} s; *all* includes the start from rest. "
        "along = max |sigma - V* t| (m), how far ahead of or behind the timed point."),
        "",
        ("| path | condition | controller | max dist all | max dist settled | RMS dist settled "
        "| max speed err settled | RMS speed err settled | along settled | status |"),
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for p in PATH_NAMES:
        for c in CONDITIONS:
            for k in CONTROLLERS + ABLATIONS:
                r = by.get((p, c, k))
                if r is None:
                    continue
                m_all, m = r["metrics"]["all"], r["metrics"]["settled"]
                status = r["status"] if r["status"] == "ok" else f"{r['status']} at {r['flown_s']:.1f} s"
                lines.append(
                    f"| {p} | {c} | {k} | {_fmt(m_all['max_dist'], 'mm')} | "
                    f"{_fmt(m['max_dist'], 'mm')} | {_fmt(m['rms_dist'], 'mm')} | "
                    f"{_fmt(m['max_speed_error'], '')} | {_fmt(m['rms_speed_error'], '')} | "
                    f"{_fmt(m['max_along_error'], '')} | {status} |"
                )
    lines += [
        "",
        "## Gains: the simplified tuning re-done for the motor lag",
        "",
        ("quadpath's default gains (all poles at -4, observer at -30) diverge on this plant. The "
         "unmodelled 72 ms motor lag is the reason: one channel (four integrators behind the lag, "
         "the observer step of docs/architecture.md, the sampled law) gives the slowest-mode rate "
         "below (1/s; positive = unstable) at dt = 2 ms (`lag_growth_rate` in bench/compare.py); "
         f"for the defaults it is {lag_growth_rate(4.0, 30.0, DT, 0.072):+.2f} 1/s, and "
         f"{lag_growth_rate(4.0, 30.0, DT, 0.001):+.2f} 1/s without the lag:"),
        "",
        *margin_table(DT, 0.072),
        "",
        ("The lag bounds lambda (about 1.75 rad/s), not k. lambda = 1.5, k = 60 "
         "(`quadpath.adapters.rotorpy.crazyflie_gains()`) was picked among lambda 1.25..1.75, "
         "k 20..80 by short RotorPy flights (circle in the step wind, figure-eight in calm air); "
         "in the model above it gives "
         f"{lag_growth_rate(1.5, 60.0, DT, 0.072):+.2f} 1/s, and "
         f"{lag_growth_rate(1.5, 60.0, DT, 0.05):+.2f} / {lag_growth_rate(1.5, 60.0, DT, 0.09):+.2f} "
         "1/s for lags of 0.05 / 0.09 s. The poles at -1.5 rad/s make every transient slow (the "
         "start from rest takes most of the first 8 s)."),
        "",
        "Who is closer to the path (RMS distance, settled window):",
        "",
    ]
    wins = 0
    total = 0
    for p in PATH_NAMES:
        for c in CONDITIONS:
            a, b = by.get((p, c, "quadpath")), by.get((p, c, "SE3Control"))
            if a is None or b is None:
                continue
            ra, rb = a["metrics"]["settled"]["rms_dist"], b["metrics"]["settled"]["rms_dist"]
            total += 1
            wins += ra < rb
            if a["status"] != "ok" or b["status"] != "ok":
                lines.append(f"- {p}, {c}: quadpath {a['status']}, SE3Control {b['status']} "
                             f"(SE3Control {1000 * rb:.1f} mm)")
                continue
            lines.append(f"- {p}, {c}: quadpath {1000 * ra:.1f} mm, SE3Control {1000 * rb:.1f} mm "
                         f"(ratio quadpath/SE3 {ra / rb:.2f})")
    lines += ["", f"quadpath is closer in {wins} of {total} cases.", ""]
    lines += ["Plots (top view, distance, speed error per condition):", ""]
    lines += [f"![{name}]({name})" for name in plots]
    lines += ["", "Wall time per flight (s, 2 flights at a time on a shared 2-core machine): "
              + ", ".join(
        f"{r['path']}/{r['condition']}/{r['controller']} {r['wall_s']:.1f}" for r in results), ""]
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
    ap.add_argument("--paths", default=",".join(PATH_NAMES))
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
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
    for p in paths:
        make_path(p)
    for c in conditions:
        make_wind(c)
    controllers = [k for k in args.controllers.split(",") if k]
    for k in controllers:
        if k not in CONTROLLERS + ABLATIONS:
            print(f"compare: --controllers: unknown {k!r}, expected {CONTROLLERS + ABLATIONS}",
                  file=sys.stderr)
            return 2
    cases = [(p, c, k) for p in paths for c in conditions for k in controllers]
    if args.controllers == ",".join(CONTROLLERS) and "circle" in paths:
        # ablation of the attitude reconstruction, on the circle only
        cases += [("circle", c, "quadpath-level") for c in conditions]
    results = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(run_case, p, c, k, duration) for p, c, k in cases]
        for fut in tqdm(as_completed(futures), total=len(futures), desc="flights", unit="flight"):
            results.append(fut.result())
    order = {case: i for i, case in enumerate(cases)}
    results.sort(key=lambda r: order[(r["path"], r["condition"], r["controller"])])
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
        {"speed": SPEED, "dt": DT, "duration": duration, "transient": TRANSIENT,
         "versions": versions, "results": slim}, indent=1) + "\n")
    for r in slim:
        m = r["metrics"]["settled"]
        print(f"{r['path']:>12} {r['condition']:>15} {r['controller']:>10}: "
              f"max dist {1000 * m['max_dist']:7.1f} mm, rms {1000 * m['rms_dist']:7.1f} mm, "
              f"max speed err {m['max_speed_error']:.3f} m/s  [{r['status']}]")
    print(f"wrote {out_dir / 'comparison.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
