"""Figures of one flight, ready for a paper: the 3D path against the flown trajectory, the
deviations, the speed and attitude errors, the rotor forces and, when present, the disturbances.

Each ``plot_*`` function returns a :class:`matplotlib.figure.Figure` (for notebooks: display it,
or ``fig.savefig(...)``); :func:`write_plots` draws every figure of a
:class:`quadpath.scenario.Flight` and saves them as PNG (200 dpi), PDF or SVG. Input is the time
series as a mapping column -> 1-D array with the columns of ``timeseries.csv`` (SI units, angles
in rad, docs/outputs.md). Labels use mathtext with units; thresholds carry the scenario's key
names (``objective.dist_max`` ...); legends sit outside the axes. Figures are drawn with
matplotlib's object API (no pyplot state, no display).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "DPI",
    "FORMATS",
    "plot_attitude_and_speed",
    "plot_deviations",
    "plot_disturbances",
    "plot_path_3d",
    "plot_rotor_forces",
    "save_figure",
    "write_plots",
]

DPI = 200
"""Resolution of PNG figures."""
FORMATS = ("png", "pdf", "svg")

_THRESHOLD = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}
_LEGEND = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0,
           "fontsize": "small", "frameon": False}


def _check(ts: Mapping[str, np.ndarray], names: tuple[str, ...]) -> int:
    missing = [n for n in names if n not in ts]
    if missing:
        raise ValueError(f"timeseries: missing column(s) {', '.join(missing)}")
    n = len(ts["t"])
    for name in names:
        if np.shape(ts[name]) != (n,):
            raise ValueError(f"timeseries.{name}: expected shape ({n},), got {np.shape(ts[name])}")
    return n


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _transient(ax, transient: float | None) -> None:
    if transient is not None:
        ax.axvline(transient, color="0.55", linestyle=":", linewidth=1.0,
                   label=f"objective.transient = {transient:g} s")


def save_figure(fig: Figure, file: str | FilePath) -> FilePath:
    """Save ``fig`` in the format of the file's suffix (png at :data:`DPI`, pdf, svg)."""
    file = FilePath(file)
    fmt = file.suffix.lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"file: expected a name ending in .png, .pdf or .svg, got {file.name!r}")
    fig.savefig(file, dpi=DPI, format=fmt)
    return file


def plot_path_3d(ts: Mapping[str, np.ndarray], path_points: np.ndarray, title: str = "") -> Figure:
    """3D view: the reference path S (``path_points``, (M, 3), drawn dashed on top so it stays
    visible where the flight follows it) and the flown trajectory P(t)."""
    _check(ts, ("t", "x", "y", "z"))
    pts = np.asarray(path_points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"path_points: expected shape (M, 3) with M >= 2, got {pts.shape}")
    fig = _figure(7.5, 6.0)
    ax = fig.add_subplot(projection="3d")
    ax.plot(ts["x"], ts["y"], ts["z"], color="tab:blue", linewidth=2.2, alpha=0.55,
            label=r"flown $P(t)$")
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color="k", linewidth=1.0, linestyle=(0, (4, 3)),
            label=r"reference path $S$")
    ax.scatter([ts["x"][0]], [ts["y"][0]], [ts["z"][0]], color="tab:red", s=25, label="start")
    ax.set_xlabel(r"$x$ [m]")
    ax.set_ylabel(r"$y$ [m]")
    ax.set_zlabel(r"$z$ [m]")
    # Equal scale on the three axes so the geometry is not distorted.
    allp = np.vstack([pts, np.column_stack([ts["x"], ts["y"], ts["z"]])])
    allp = allp[np.all(np.isfinite(allp), axis=1)]  # a diverged flight may end in NaN
    if len(allp) < 2:
        allp = pts
    centre = 0.5 * (allp.max(axis=0) + allp.min(axis=0))
    half = 0.5 * max(float(np.ptp(allp, axis=0).max()), 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    fig.legend(loc="outside lower center", ncols=3, frameon=False)
    ax.set_title(title or "path and flown trajectory")
    return fig


def plot_deviations(ts: Mapping[str, np.ndarray], dist_max: float | None = None,
                    transient: float | None = None) -> Figure:
    """e1, e2 and dist(P, S) against time; linear and logarithmic distance panels, with the
    threshold ``objective.dist_max``."""
    _check(ts, ("t", "e1", "e2", "dist"))
    t = ts["t"]
    fig = _figure(8.5, 7.0)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, ts["e1"], label=r"$e_1$ (along $n_1$)")
    ax1.plot(t, ts["e2"], label=r"$e_2$ (along $n_2$)")
    ax1.set_ylabel(r"deviation $e_i$ [m]")
    ax2.plot(t, ts["dist"], color="tab:green", label=r"$\mathrm{dist}(P, S)$")
    ax3.semilogy(t, np.maximum(ts["dist"], 1e-12), color="tab:green",
                 label=r"$\mathrm{dist}(P, S)$")
    ax2.set_ylabel(r"$\mathrm{dist}(P, S)$ [m]")
    ax3.set_ylabel(r"$\mathrm{dist}(P, S)$ [m], log")
    for ax in (ax2, ax3):
        if dist_max is not None:
            ax.axhline(dist_max, **_THRESHOLD, label=f"objective.dist_max = {dist_max:g} m")
    for ax in (ax1, ax2, ax3):
        _transient(ax, transient)
        ax.legend(**_LEGEND)
        ax.grid(alpha=0.3)
    ax3.set_xlabel(r"$t$ [s]")
    ax1.set_title("deviation from the path")
    return fig


def plot_attitude_and_speed(ts: Mapping[str, np.ndarray], reference_speed: float,
                            speed_error_max: float | None = None,
                            yaw_error_max_deg: float | None = None,
                            transient: float | None = None) -> Figure:
    """Along-path speed error sigma' - V* (m/s) with the band ``objective.speed_error_max`` (a
    fraction of V*), yaw error with ``objective.yaw_error_max_deg``, pitch and roll (degrees)."""
    _check(ts, ("t", "sigma_dot", "dyaw", "pitch", "roll"))
    t = ts["t"]
    fig = _figure(8.5, 7.0)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, ts["sigma_dot"] - reference_speed, label=r"$\dot\sigma - V^*$")
    if speed_error_max is not None:
        band = speed_error_max * reference_speed
        ax1.axhline(band, **_THRESHOLD,
                    label=f"objective.speed_error_max = {speed_error_max:g} " + r"$V^*$")
        ax1.axhline(-band, **_THRESHOLD)
    ax1.set_ylabel(r"$\dot\sigma - V^*$ [m/s]")
    ax2.plot(t, np.degrees(ts["dyaw"]), color="tab:orange", label=r"$\phi - \phi^*(s)$")
    if yaw_error_max_deg is not None:
        ax2.axhline(yaw_error_max_deg, **_THRESHOLD,
                    label=f"objective.yaw_error_max_deg = {yaw_error_max_deg:g}" + r"$^\circ$")
        ax2.axhline(-yaw_error_max_deg, **_THRESHOLD)
    ax2.set_ylabel(r"yaw error $\phi - \phi^*$ [deg]")
    ax3.plot(t, np.degrees(ts["pitch"]), label=r"pitch $\theta$")
    ax3.plot(t, np.degrees(ts["roll"]), label=r"roll $\psi$")
    ax3.set_ylabel(r"attitude [deg]")
    ax3.set_xlabel(r"$t$ [s]")
    for ax in (ax1, ax2, ax3):
        _transient(ax, transient)
        ax.legend(**_LEGEND)
        ax.grid(alpha=0.3)
    # The start (vehicle at rest, reference at full speed) dwarfs the steady state: zoom the
    # error panels on the window objective (5) judges when the thresholds are known.
    if transient is not None:
        after = t >= transient
        for ax, values, limit in (
            (ax1, ts["sigma_dot"] - reference_speed,
             None if speed_error_max is None else speed_error_max * reference_speed),
            (ax2, np.degrees(ts["dyaw"]), yaw_error_max_deg),
        ):
            finite = values[after][np.isfinite(values[after])]
            if limit is not None and finite.size:
                top = 1.6 * max(limit, float(np.max(np.abs(finite))))
                ax.set_ylim(-top, top)
    ax1.set_title("speed and attitude" + ("" if transient is None else
                                          r" (errors zoomed on $t \geq$ transient)"))
    return fig


def plot_rotor_forces(ts: Mapping[str, np.ndarray], rotor_max: float | None = None) -> Figure:
    """Rotor forces F1..F4 (N): against the limits [0, vehicle.Fmax] when set (top) and zoomed
    to the forces flown (bottom)."""
    _check(ts, ("t", "F1", "F2", "F3", "F4"))
    t = ts["t"]
    fig = _figure(8.5, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for ax in (top, bottom):
        for i in range(1, 5):
            ax.plot(t, ts[f"F{i}"], linewidth=1.0, label=f"$F_{i}$")
        ax.set_ylabel(r"rotor force [N]")
        ax.grid(alpha=0.3)
    if rotor_max is not None:
        top.axhline(rotor_max, **_THRESHOLD, label=f"vehicle.Fmax = {rotor_max:g} N")
        top.axhline(0.0, **_THRESHOLD)
    top.legend(**_LEGEND)
    top.set_title("rotor forces" + ("" if rotor_max is None else f" (limits 0 and {rotor_max:g} N)"))
    bottom.set_title("zoomed on the forces flown", fontsize="small")
    bottom.set_xlabel(r"$t$ [s]")
    return fig


def plot_disturbances(ts: Mapping[str, np.ndarray],
                      external_force: Callable[[float, Any, Any], Any] | None = None,
                      noise: Any = None) -> Figure:
    """The disturbances of the flight: the external force f(t, P, V) (N, wind and forces of
    ``[[disturbances.wind]]``) along the flown states, and, with ``noise`` (the flight's
    :class:`quadpath.flight.disturbances.MeasurementNoise`), the measurement error the controller
    saw, measured minus true (columns x_meas ... yaw_meas), position in mm and yaw in mrad.
    Either may be None; with neither, ValueError."""
    if external_force is None and noise is None:
        raise ValueError("external_force, noise: expected at least one disturbance")
    _check(ts, ("t", "x", "y", "z", "vx", "vy", "vz", "yaw")
           + (("x_meas", "y_meas", "z_meas", "yaw_meas") if noise is not None else ()))
    t = ts["t"]
    panels = (["force"] if external_force is not None else []) + (
        ["position noise", "yaw noise"] if noise is not None else [])
    fig = _figure(8.5, 2.6 * len(panels) + 0.8)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    if noise is not None:
        yaw_error = np.angle(np.exp(1j * (ts["yaw_meas"] - ts["yaw"])))  # wrapped, like the sensor
        n = np.column_stack([ts["x_meas"] - ts["x"], ts["y_meas"] - ts["y"], ts["z_meas"] - ts["z"],
                             yaw_error])
    for ax, panel in zip(axes, panels):
        if panel == "force":
            P = np.column_stack([ts["x"], ts["y"], ts["z"]])
            V = np.column_stack([ts["vx"], ts["vy"], ts["vz"]])
            f = np.array([external_force(float(ti), p, v) for ti, p, v in zip(t, P, V)])
            for i, axis in enumerate("xyz"):
                ax.plot(t, f[:, i], label=f"$f_{axis}$")
            ax.set_ylabel(r"external force $f$ [N]")
            ax.set_title("wind and external forces ([[disturbances.wind]])", fontsize="medium")
        elif panel == "position noise":
            for i, axis in enumerate("xyz"):
                ax.plot(t, 1e3 * n[:, i], linewidth=0.5, alpha=0.7, label=f"$n_{axis}$")
            ax.set_ylabel(r"position error [mm]")
            ax.set_title(f"measured minus true (disturbances.noise_position = {noise.position:g} m, "
                         f"noise_yaw = {noise.yaw:g} rad)", fontsize="medium")
        else:
            ax.plot(t, 1e3 * n[:, 3], linewidth=0.5, color="tab:purple", label=r"$n_\phi$")
            ax.set_ylabel(r"yaw error [mrad]")
        ax.legend(**_LEGEND)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$t$ [s]")
    return fig


def write_plots(flight: Any, out_dir: str | FilePath, fmt: str = "png") -> list[FilePath]:
    """Draw every figure of ``flight`` (a :class:`quadpath.scenario.Flight`) into ``out_dir`` as
    ``path_3d``, ``deviations``, ``speed_attitude``, ``rotor_forces`` and, with wind or noise,
    ``disturbances`` (``flight.external_force``, ``flight.noise``), in format ``fmt`` (png, pdf or svg). Returns the files written."""
    if fmt not in FORMATS:
        raise ValueError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    ts = flight.timeseries
    sc = flight.scenario
    obj = sc.objective
    transient = flight.summary["transient_s"]
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "path_3d": plot_path_3d(ts, flight.path_points, title=(
            f"{sc.name}: {sc.path.type}, $V^* = {sc.reference.speed:g}$ m/s")),
        "deviations": plot_deviations(ts, dist_max=obj.dist_max, transient=transient),
        "speed_attitude": plot_attitude_and_speed(
            ts, sc.reference.speed, speed_error_max=obj.speed_error_max,
            yaw_error_max_deg=obj.yaw_error_max_deg, transient=transient),
        "rotor_forces": plot_rotor_forces(ts, rotor_max=flight.rotor_max),
    }
    force, noise = flight.external_force, flight.noise
    if force is not None or noise is not None:
        figures["disturbances"] = plot_disturbances(ts, external_force=force, noise=noise)
    return [save_figure(fig, out / f"{name}.{fmt}") for name, fig in figures.items()]
