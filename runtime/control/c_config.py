"""What the C controller's ``qp_init`` receives, computed in Python: ``qp_params``, ``qp_gains`` and
the observer tables ``qp_observer``, as values (for the ctypes wrapper) or as a C header (firmware).

The observer tables are those of the Python controller, computed once for the chosen gains and
dt: the first-order-hold matrices of :func:`quadpath.control.observer.discretize_foh` and the
first row ``tz = (1, dt, dt^2/2, dt^3/6, dt^4/24)`` of
:func:`quadpath.control.observer.open_loop_matrices` (docs/architecture.md, controller step 6).
Field names and order are those of the controller contract (``quadpath.derive.contract``).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np
from quadpath.control.along_path import model as along_path_model
from quadpath.control.observer import discretize_foh, open_loop_matrices
from quadpath.control.reference import as_heading_rate
from quadpath.control.tuning import Gains
from quadpath.flight.vehicle import G, Vehicle

__all__ = ["config_of", "controller_config", "emit_config", "header_text", "observer_tables"]


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return v


def observer_tables(gains: Gains, dt: float) -> dict[str, np.ndarray]:
    """``qp_observer`` for ``gains.a``, ``gains.k`` and ``dt``: ``Ad (5, 5)``, ``By0``, ``By1``,
    ``Bu`` and ``tz`` (5,), then the along-path LQG's model ``Phi_s (5, 5)``, ``Gam_s (5,)`` (R16,
    :func:`quadpath.control.along_path.model`): the numbers :class:`quadpath.control.observer.ObserverBank`
    and :class:`quadpath.control.along_path.AlongPathLQG` use."""
    Ad, By0, By1, Bu = discretize_foh(gains.a, gains.k, dt)
    Phi_s, Gam_s = along_path_model(dt)
    T, _c = open_loop_matrices(dt)
    return {"Ad": Ad, "By0": By0, "By1": By1, "Bu": Bu, "tz": T[0].copy(), "Phi_s": Phi_s, "Gam_s": Gam_s}


def controller_config(vehicle: Vehicle, gains: Gains, speed: float, dt: float, *, g: float = G, l: float = 0.5,
                      pos_limit: float = 1.0e4, limit_forces: bool = True,
                      max_heading_rate: float | None = None,
                      inertia_estimate: bool = True) -> dict[str, dict[str, Any]]:
    """``{"qp_params": ..., "qp_gains": ..., "qp_observer": ...}``, each a field -> value dict in
    the order of the C struct (arguments as for :class:`quadpath.control.c_controller.CController`;
    the int field ``inertia_estimate`` stays an int)."""
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle: expected a quadpath.flight.vehicle.Vehicle, got {type(vehicle)}")
    dt = _finite("dt", dt)
    params = {
        "g": _finite("g", g), "l": _finite("l", l), "m": vehicle.m, "l_arm": vehicle.l_arm, "J0": vehicle.J0,
        "Jpsi": vehicle.Jpsi, "C_rho": vehicle.C_rho,
        "F_max": vehicle.Fmax if (limit_forces and vehicle.Fmax is not None) else 0.0,
        "dt": dt, "pos_limit": _finite("pos_limit", pos_limit),
        "max_heading_rate": as_heading_rate(max_heading_rate), "inertia_estimate": int(bool(inertia_estimate)),
    }
    cgains = {"gamma": tuple(gains.gamma), "k": float(gains.k), "a": tuple(gains.a), "N": tuple(gains.N),
              "V_star": _finite("speed", speed), "lqg": int(gains.lqg),
              "kf_s": tuple(gains.kf_s) if gains.lqg else (0.0,) * 5,
              "kc_s": tuple(gains.kc_s) if gains.lqg else (0.0,) * 5,
              "nu_s": float(gains.nu_s) if gains.lqg else 0.0}
    return {"qp_params": params, "qp_gains": cgains, "qp_observer": observer_tables(gains, dt)}


def header_text(config: dict[str, dict[str, Any]], prefix: str, guard: str, source: str) -> str:
    """A C header with ``static const qp_params <prefix>_params``, ``qp_gains <prefix>_gains`` and
    ``qp_observer <prefix>_observer`` holding ``config`` (:func:`controller_config`); ``source``
    names what the numbers come from (written into the banner)."""
    from quadpath.derive.render_controller import render_text

    if not (prefix.isidentifier() and guard.isidentifier()):
        raise ValueError(f"prefix, guard: expected C identifiers, got {prefix!r}, {guard!r}")
    structs = {name: {key: value if isinstance(value, int) else np.asarray(value, dtype=float).tolist()
                      for key, value in values.items()}
               for name, values in config.items()}
    return render_text("controller_config.h.jinja", source=source, prefix=prefix, guard=guard, structs=structs)


def config_of(controller: Any) -> dict[str, dict[str, Any]]:
    """:func:`controller_config` of an observer-based controller (its ``vehicle``, ``gains``,
    ``speed``, ``dt``, ``g``, ``l``, ``pos_limit``, ``limit_forces``, ``max_heading_rate``,
    ``inertia_estimate``)."""
    if getattr(controller, "measures", None) != "position_yaw" or not hasattr(controller, "gains") \
            or getattr(controller, "dt", None) is None:
        raise ValueError("controller: expected the observer-based controller (controller.type = \"observer\"), "
                         f"got {type(controller).__name__}")
    return controller_config(controller.vehicle, controller.gains, controller.speed, controller.dt,
                             g=controller.g, l=controller.l, pos_limit=controller.pos_limit,
                             limit_forces=controller.limit_forces, max_heading_rate=controller.max_heading_rate,
                             inertia_estimate=getattr(controller, "inertia_estimate", True))


def emit_config(controller: Any, out_dir: str | pathlib.Path, source: str, name: str = "qp_config") -> pathlib.Path:
    """Write ``out_dir/<name>.h`` (:func:`header_text` of :func:`config_of`): ``<name>_params``,
    ``<name>_gains`` and ``<name>_observer``, ready for ``qp_init``; returns the path."""
    if not name.isidentifier():
        raise ValueError(f"name: expected a C identifier, got {name!r}")
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.h"
    path.write_text(header_text(config_of(controller), name, name.upper() + "_H", source), encoding="utf-8")
    return path
