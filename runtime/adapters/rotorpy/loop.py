"""A fixed-step closed loop on RotorPy's ``Multirotor.step`` and its hover initial state."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from quadpath.adapters.rotorpy.mapping import as_vector
from quadpath.flight.vehicle import G


def hover_state(position: Any, yaw: float, quad_params: Mapping) -> dict:
    """RotorPy initial state at rest at ``position`` with heading ``yaw``, rotors at hover speed."""
    from scipy.spatial.transform import Rotation

    position = as_vector("position", position, 3)
    w_hover = math.sqrt(quad_params["mass"] * G / (quad_params["num_rotors"] * quad_params["k_eta"]))
    return {
        "x": position.copy(),
        "v": np.zeros(3),
        "q": Rotation.from_euler("z", float(yaw)).as_quat(),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(quad_params["num_rotors"], w_hover),
    }


def _hover_command(state: Mapping, vehicle: Any) -> dict:
    """A ``cmd_ctbm`` command holding the state's rotor speeds (for the first IMU sample)."""
    speeds = np.asarray(state["rotor_speeds"], dtype=float)
    thrusts = vehicle.k_eta * speeds**2
    return {"cmd_thrust": float(np.sum(thrusts)), "cmd_moment": np.zeros(3),
            "cmd_motor_speeds": speeds, "cmd_motor_thrusts": thrusts,
            "cmd_q": np.array([0.0, 0.0, 0.0, 1.0]), "cmd_w": np.zeros(3), "cmd_v": np.zeros(3),
            "cmd_acc": np.zeros(3)}


def fly(
    vehicle: Any,
    controller: Any,
    trajectory: Any,
    wind: Any,
    initial_state: Mapping,
    t_final: float,
    dt: float,
    progress: Callable[[int, int], None] | None = None,
    imu: Any = None,
) -> dict:
    """Fixed-step closed loop on RotorPy's ``Multirotor.step`` (same order as ``simulate``).

    Per step: ``control = controller.update(t, state, trajectory.update(t))``, with ``imu`` (a
    RotorPy ``Imu``) also ``imu=`` its measurement of the state (the acceleration from
    ``vehicle.statedot`` under the previous command; the rotor speeds, not the command, set it);
    the wind at
    ``t + dt`` is written into the state (RotorPy's convention); ``state = vehicle.step(...)``.
    Stops early (``status`` "diverged") like RotorPy's safety exit: |v| > 20 m/s, |w| > 100 rad/s
    or a non-finite state. Returns arrays ``t`` (N,), ``x``, ``v`` (N, 3), ``q`` (N, 4), ``w``,
    ``wind``, ``rotor_speeds``, ``cmd_thrust`` (N,), ``cmd_moment`` (N, 3), ``quadpath_status``
    (N,: the control dict's status code, 0 for a controller without one),
    ``quadpath_v_target`` (N,: the target speed the law drove its reference to, m/s; NaN without one),
    ``quadpath_v_governor`` (N,: its governor's part of it) and ``status``.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a positive finite step (s), got {dt!r}")
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final: expected a positive finite duration (s), got {t_final!r}")
    n = round(t_final / dt)
    state = {k: np.array(v, dtype=float) for k, v in initial_state.items()}
    state["wind"] = np.asarray(wind.update(0.0, state["x"]), dtype=float)
    keys = ("x", "v", "q", "w", "wind", "rotor_speeds")
    rec: dict[str, list] = {k: [] for k in keys + ("t", "cmd_thrust", "cmd_moment",
                                                   "quadpath_status", "quadpath_v_target",
                                                   "quadpath_v_governor")}
    status = "ok"
    control = None
    for i in range(n + 1):
        t = i * dt
        if imu is None:
            control = controller.update(t, state, trajectory.update(t))
        else:
            acceleration = vehicle.statedot(state, control or _hover_command(state, vehicle), dt)
            control = controller.update(t, state, trajectory.update(t),
                                        imu=imu.measurement(state, acceleration))
        rec["t"].append(t)
        for k in keys:
            rec[k].append(np.array(state[k], dtype=float))
        rec["cmd_thrust"].append(float(control["cmd_thrust"]))
        rec["cmd_moment"].append(np.array(control["cmd_moment"], dtype=float))
        rec["quadpath_status"].append(int(control.get("quadpath_status", 0)))
        rec["quadpath_v_target"].append(float(control.get("quadpath_v_target", math.nan)))
        rec["quadpath_v_governor"].append(float(control.get("quadpath_v_governor", math.nan)))
        if i == n:
            break
        state["wind"] = np.asarray(wind.update(t + dt, state["x"]), dtype=float)
        state = vehicle.step(state, control, dt)
        if (
            not all(np.all(np.isfinite(state[k])) for k in keys)
            or np.any(np.abs(state["v"]) > 20.0)
            or np.any(np.abs(state["w"]) > 100.0)
        ):
            status = "diverged"
            break
        if progress is not None:
            progress(i + 1, n)
    out = {k: np.array(v) for k, v in rec.items()}
    out["status"] = status
    return out
