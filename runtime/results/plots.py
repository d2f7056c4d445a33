"""PNG plots of one flight: 3D path against the flown trajectory, deviations, speed and attitude
errors, rotor forces.

Input is the time series as a mapping column -> 1-D array, with the columns of
``timeseries.csv`` (t, x, y, z, yaw, pitch, roll, e1, e2, dyaw, dist, sigma_dot, F1..F4; SI units,
angles in rad). Figures are drawn with matplotlib's object API on the Agg canvas, so no display
and no global pyplot state are involved.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path as FilePath

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "plot_attitude_and_speed",
    "plot_deviations",
    "plot_path_3d",
    "plot_rotor_forces",
    "write_plots",
]

_REQUIRED = ("t", "x", "y", "z", "yaw", "pitch", "roll", "e1", "e2", "dyaw", "dist", "sigma_dot")


def _check(ts: Mapping[str, np.ndarray], names: tuple[str, ...]) -> int:
    missing = [n for n in names if n not in ts]
    if missing:
        raise ValueError(f"timeseries: missing column(s) {', '.join(missing)}")
    n = len(ts["t"])
    for name in names:
        if np.shape(ts[name]) != (n,):
            raise ValueError(f"timeseries.{name}: expected shape ({n},), got {np.shape(ts[name])}")
    return n


def _save(fig: Figure, file: FilePath) -> FilePath:
    FigureCanvasAgg(fig)
    fig.savefig(file, dpi=110)
    return file


def _transient_line(ax, transient: float | None) -> None:
    if transient is not None:
        ax.axvline(transient, color="0.6", linestyle=":", linewidth=1.0, label="end of transient")


def plot_path_3d(
    ts: Mapping[str, np.ndarray], path_points: np.ndarray, file: str | FilePath, title: str = ""
) -> FilePath:
    """3D view: the reference path (``path_points``, (M, 3)) and the flown trajectory (x, y, z)."""
    _check(ts, ("t", "x", "y", "z"))
    pts = np.asarray(path_points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"path_points: expected shape (M, 3) with M >= 2, got {pts.shape}")
    fig = Figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color="k", linewidth=1.0, label="path S")
    ax.plot(ts["x"], ts["y"], ts["z"], color="tab:blue", linewidth=1.2, label="flown P(t)")
    ax.scatter([ts["x"][0]], [ts["y"][0]], [ts["z"][0]], color="tab:red", s=20, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    # Equal scale on the three axes so the geometry is not distorted.
    allp = np.vstack([pts, np.column_stack([ts["x"], ts["y"], ts["z"]])])
    centre = 0.5 * (allp.max(axis=0) + allp.min(axis=0))
    half = 0.5 * max(float(np.ptp(allp, axis=0).max()), 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.legend(loc="upper left")
    ax.set_title(title or "path and flown trajectory")
    return _save(fig, FilePath(file))


def plot_deviations(
    ts: Mapping[str, np.ndarray],
    file: str | FilePath,
    dist_max: float | None = None,
    transient: float | None = None,
) -> FilePath:
    """e1, e2 and dist(P, S) against time; linear and logarithmic distance panels."""
    _check(ts, ("t", "e1", "e2", "dist"))
    t = ts["t"]
    fig = Figure(figsize=(8.0, 7.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, ts["e1"], label="e1 (n1, horizontal normal)")
    ax1.plot(t, ts["e2"], label="e2 (n2)")
    ax1.set_ylabel("deviation [m]")
    ax1.legend(loc="upper right")
    ax2.plot(t, ts["dist"], color="tab:green", label="dist(P, S)")
    ax3.semilogy(t, np.maximum(ts["dist"], 1e-12), color="tab:green", label="dist(P, S)")
    for ax in (ax2, ax3):
        if dist_max is not None:
            ax.axhline(dist_max, color="tab:red", linestyle="--", linewidth=1.0, label="e_max")
        _transient_line(ax, transient)
        ax.set_ylabel("distance [m]")
        ax.legend(loc="upper right")
    _transient_line(ax1, transient)
    ax3.set_xlabel("t [s]")
    ax1.set_title("deviation from the path")
    return _save(fig, FilePath(file))


def plot_attitude_and_speed(
    ts: Mapping[str, np.ndarray],
    file: str | FilePath,
    reference_speed: float,
    speed_error_max: float | None = None,
    yaw_error_max: float | None = None,
    transient: float | None = None,
) -> FilePath:
    """Along-path speed error sigma' - V* (m/s), yaw error, pitch and roll (degrees)."""
    _check(ts, ("t", "sigma_dot", "dyaw", "pitch", "roll"))
    t = ts["t"]
    fig = Figure(figsize=(8.0, 7.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, ts["sigma_dot"] - reference_speed, label="sigma' - V*")
    if speed_error_max is not None:
        for sign in (1.0, -1.0):
            ax1.axhline(sign * speed_error_max, color="tab:red", linestyle="--", linewidth=1.0)
    ax1.set_ylabel("speed error [m/s]")
    ax2.plot(t, np.degrees(ts["dyaw"]), color="tab:orange", label="yaw error")
    if yaw_error_max is not None:
        for sign in (1.0, -1.0):
            ax2.axhline(np.degrees(sign * yaw_error_max), color="tab:red", linestyle="--", lw=1.0)
    ax2.set_ylabel("yaw error [deg]")
    ax3.plot(t, np.degrees(ts["pitch"]), label="pitch theta")
    ax3.plot(t, np.degrees(ts["roll"]), label="roll psi")
    ax3.set_ylabel("attitude [deg]")
    ax3.set_xlabel("t [s]")
    for ax in (ax1, ax2, ax3):
        _transient_line(ax, transient)
        ax.legend(loc="upper right")
    ax1.set_title("along-path speed and attitude")
    return _save(fig, FilePath(file))


def plot_rotor_forces(
    ts: Mapping[str, np.ndarray], file: str | FilePath, rotor_max: float | None = None
) -> FilePath:
    """Rotor forces F1..F4 (N): against the limits [0, Fmax] when set (top) and zoomed to the
    forces flown (bottom)."""
    _check(ts, ("t", "F1", "F2", "F3", "F4"))
    t = ts["t"]
    fig = Figure(figsize=(8.0, 6.5))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for ax in (top, bottom):
        for i in range(1, 5):
            ax.plot(t, ts[f"F{i}"], linewidth=1.0, label=f"F{i}")
        ax.set_ylabel("rotor force [N]")
    if rotor_max is not None:
        top.axhline(rotor_max, color="tab:red", linestyle="--", linewidth=1.0, label="Fmax")
        top.axhline(0.0, color="tab:red", linestyle="--", linewidth=1.0)
    top.legend(loc="upper right", ncol=5)
    top.set_title(
        "rotor forces" + ("" if rotor_max is None else f" (limits 0 and {rotor_max:g} N)")
    )
    bottom.set_xlabel("t [s]")
    return _save(fig, FilePath(file))


def write_plots(
    ts: Mapping[str, np.ndarray],
    path_points: np.ndarray,
    out_dir: str | FilePath,
    *,
    reference_speed: float,
    dist_max: float | None = None,
    speed_error_max: float | None = None,
    yaw_error_max: float | None = None,
    transient: float | None = None,
    rotor_max: float | None = None,
    title: str = "",
) -> list[FilePath]:
    """Write path_3d.png, deviations.png, speed_attitude.png and rotor_forces.png into ``out_dir``.

    ``speed_error_max`` is in m/s and ``yaw_error_max`` in rad (absolute bands drawn on the plots).
    Returns the files written.
    """
    _check(ts, _REQUIRED + ("F1", "F2", "F3", "F4"))
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_path_3d(ts, path_points, out / "path_3d.png", title=title),
        plot_deviations(ts, out / "deviations.png", dist_max=dist_max, transient=transient),
        plot_attitude_and_speed(
            ts,
            out / "speed_attitude.png",
            reference_speed,
            speed_error_max=speed_error_max,
            yaw_error_max=yaw_error_max,
            transient=transient,
        ),
        plot_rotor_forces(ts, out / "rotor_forces.png", rotor_max=rotor_max),
    ]
