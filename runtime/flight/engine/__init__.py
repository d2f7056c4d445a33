"""The C flight engine: the whole sampled closed loop of :func:`quadpath.simulate.simulate` in C.

One ctypes call per flight (``qp_engine_fly``, qp_engine.c beside this module) runs, every
controller sample, the generated controller's ``qp_step`` (generated/quadpath_controller.c, built
with the host compiler by :func:`quadpath.control.c_controller.build_library`, cached), then the
plant of eqs. 4 and 8 (qp_plant.c: RK4 with the rotor forces held, the arithmetic of
:meth:`quadpath.flight.plant.Plant.steps` operation for operation, rotor limits, the plant's own
mass and inertia, so any mismatch), with the external force (wind through drag, force
profiles), the measurement noise (:mod:`quadpath.flight.tables`) and the faults
(:mod:`quadpath.flight.faults`) handed in as arrays. It returns the recorded columns of
``quadpath.simulate.BASE_COLUMNS``, ``v_target`` and ``v_governor`` (the controller's target speeds); ``simulate(..., engine="c")`` post-processes them into the
same :class:`quadpath.simulate.SimulationResult` as the Python engine.

The controller flown is a :class:`quadpath.control.c_controller.CController` (given, or built
from an :class:`quadpath.control.ObserverController` with the same path, model,
gains, rates and the Python controller's observer matrices). Path jets in C:
:mod:`quadpath.flight.engine.jets`. The engine flies the observer-based controller only (the
state feedback of eq. 21 has no C twin).
"""

from __future__ import annotations

import ctypes
import math
import pathlib
import weakref
from typing import Any

import numpy as np
from quadpath.control.c_controller import CController
from quadpath.flight.faults import FaultSchedule
from quadpath.flight.plant import Plant
from quadpath.flight.tables import force_table, noise_table

__all__ = ["ENGINE_DIR", "engine_controller", "fly"]

ENGINE_DIR = pathlib.Path(__file__).resolve().parent
"""Folder of qp_engine.{c,h} and qp_plant.{c,h} (package data)."""

ENGINE_SOURCES = (ENGINE_DIR / "qp_engine.c", ENGINE_DIR / "qp_plant.c")
N_COLUMNS = 30  # quadpath.simulate.BASE_COLUMNS, then v_target, v_governor

_controllers: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class _Plant(ctypes.Structure):
    _fields_ = [("inv_m", ctypes.c_double), ("c_rho", ctypes.c_double), ("a_pitch", ctypes.c_double),
                ("a_roll", ctypes.c_double), ("g", ctypes.c_double), ("F_max", ctypes.c_double),
                ("n_forces", ctypes.c_int), ("n_steps", ctypes.c_long),
                ("drag", ctypes.c_void_p), ("profile", ctypes.c_void_p)]


class _Inputs(ctypes.Structure):
    _fields_ = [("n_samples", ctypes.c_long), ("substeps", ctypes.c_int), ("h", ctypes.c_double),
                ("dt", ctypes.c_double), ("record_every", ctypes.c_int),
                ("noise", ctypes.c_void_p), ("offset", ctypes.c_void_p), ("dropout", ctypes.c_void_p),
                ("clock", ctypes.c_void_p), ("restart", ctypes.c_void_p), ("teleport", ctypes.c_void_p)]


def engine_controller(controller: Any) -> CController:
    """The C controller the engine flies for ``controller``: itself when it is a
    :class:`CController` built with the engine sources, else (an ObserverController, or a
    CController without them) an equivalent one, cached per controller object."""
    if isinstance(controller, CController) and controller.precision != "double":
        raise ValueError('controller: the C engine flies the double build (precision="double")')
    if isinstance(controller, CController) and hasattr(controller._lib, "qp_engine_fly"):
        return controller
    cached = _controllers.get(controller)
    if cached is not None:
        return cached
    from quadpath.control import ObserverController
    from quadpath.flight.engine.jets import c_jet_path

    if isinstance(controller, CController):
        raise ValueError("controller: build the CController with "
                         "extra_sources=quadpath.flight.engine.ENGINE_SOURCES, extra_include_dirs="
                         "[ENGINE_DIR] to fly it in the C engine, or pass the ObserverController")
    if not isinstance(controller, ObserverController):
        raise ValueError('engine: "c" flies the observer-based controller only, got '
                         f"{type(controller).__name__} (use engine = \"python\")")
    gains = controller.gains
    c = CController(
        c_jet_path(controller.path), controller.vehicle, gains, controller.speed,
        controller.dt, g=controller.g, l=controller.l, pos_limit=controller.pos_limit,
        limit_forces=controller.limit_forces, search_samples=controller.search_samples,
        max_heading_rate=controller.max_heading_rate, inertia_estimate=controller.inertia_estimate,
        extra_sources=ENGINE_SOURCES, extra_include_dirs=[ENGINE_DIR])
    _controllers[controller] = c
    return c


def _ptr(a: np.ndarray | None) -> int | None:
    return None if a is None else a.ctypes.data


def fly(controller: Any, plant: Plant, x0: list[float], n: int, cdt: float, substeps: int,
        h: float, noise: Any = None, faults: FaultSchedule | None = None,
        record_every: int = 1) -> np.ndarray:
    """Fly samples ``0..n`` (period ``cdt``, ``substeps`` plant steps of ``h`` each) from the
    plant state ``x0`` (12,); returns the recorded columns (30, rows): BASE_COLUMNS, then v_target, v_governor.

    ``controller`` is reset first (as ``simulate`` does); ``noise`` a MeasurementNoise,
    ``faults`` a :class:`quadpath.flight.faults.FaultSchedule` over the same samples.
    """
    c = engine_controller(controller)
    c.reset()
    lib = c._lib
    n_samples = n + 1
    table = force_table(plant.external_force, n_samples, cdt, substeps, h)
    keep: list[Any] = []
    mix = plant.mixing
    cplant = _Plant(mix.inv_m, mix.c_rho, mix.a_pitch, mix.a_roll, plant.g,
                    plant.fmax if plant.fmax is not None else 0.0, 0, 0, None, None)
    if table is not None:
        drag, profile = (np.ascontiguousarray(a) for a in table)
        keep += [drag, profile]
        cplant.n_forces, cplant.n_steps = drag.size, profile.shape[1]
        cplant.drag, cplant.profile = _ptr(drag), _ptr(profile)
    inputs = _Inputs(n_samples, substeps, h, cdt, record_every)
    noise_rows = noise_table(noise, n_samples)
    if noise_rows is not None:
        noise_rows = np.ascontiguousarray(noise_rows)
        keep.append(noise_rows)
        inputs.noise = _ptr(noise_rows)
    if faults is not None:
        if faults.clock.shape != (n_samples,):
            raise ValueError(f"faults: the schedule has {faults.clock.size} samples, the flight {n_samples}")
        arrays = {
            "offset": np.ascontiguousarray(faults.offset, dtype=float),
            "dropout": np.ascontiguousarray(faults.dropout, dtype=np.uint8),
            "clock": np.ascontiguousarray(faults.clock, dtype=float),
            "restart": np.ascontiguousarray(faults.restart, dtype=np.uint8),
            "teleport": np.ascontiguousarray(faults.teleport, dtype=float),
        }
        keep += list(arrays.values())
        for name, a in arrays.items():
            setattr(inputs, name, _ptr(a))
    rows = math.ceil(n_samples / record_every)
    rec = np.empty((N_COLUMNS, rows))
    state = (ctypes.c_double * 12)(*x0)
    lib.qp_engine_fly.restype = ctypes.c_long
    lib.qp_engine_fly.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Plant), ctypes.POINTER(_Inputs),
                                  ctypes.c_double * 12, ctypes.c_void_p]
    written = lib.qp_engine_fly(ctypes.addressof(c._c), ctypes.byref(cplant), ctypes.byref(inputs), state,
                                _ptr(rec))
    if written != rows:
        raise RuntimeError(f"qp_engine_fly: wrote {written} rows, expected {rows}")
    return rec
