"""Closed-loop simulation: the RK4 plant (eqs. 4, 8) with a controller, sampled or continuous.

API (stable; the scenario, CLI and plots build on it)::

    from quadpath.simulate import initial_state, simulate
    x0 = initial_state(path, offset_e1=0.3, offset_e2=0.4)          # at rest, 0.5 m off the path
    result = simulate(path, controller, duration=20.0, state0=x0,
                      plant=None,            # default Plant(controller.vehicle): no mismatch
                      dt=None,               # plant RK4 step; default <= 1 ms dividing controller.dt
                      mode="sampled",        # or "continuous" (a ContinuousController)
                      noise=None,            # quadpath.flight.disturbances.MeasurementNoise
                      record_every=1,        # record every n-th controller sample (plant step)
                      progress=False)        # tqdm progress bar
    result["dist"], result.columns (dict of 1-D arrays), result.meta (dict), result.to_csv(file)

Modes:

* ``"sampled"``: the controller runs every ``controller.dt`` (its own rate) and its rotor forces
  are held (zero-order hold) over ``controller.dt / dt`` plant RK4 steps. The observer
  controller gets ``(t, x, y, z, yaw)`` (yaw wrapped to (-pi, pi] like a sensor, plus ``noise``);
  the state-feedback controller gets the true 12-state.
* ``"continuous"``: the state-feedback law (eq. 21) is evaluated inside the integrator at
  every RK4 stage; the extension states (ubar1, rho1, u2, rho2, eq. 10) are integrated with the
  plant (16 states). At each stage ``s`` comes from Newton warm-started at the last step's ``s``
  and ``sigma`` from the last step's value plus the 4-point Gauss-Legendre arc increment.

Recorded columns (SI units, rad), one row per recorded sample, the state at the sample time and
the forces applied from it: ``t, x, y, z, vx, vy, vz, yaw, pitch, roll, yaw_rate, pitch_rate,
roll_rate, ubar1, rho1, u2, rho2, F1..F4, status, s_controller``, what the controller was
given, ``t_meas, x_meas, y_meas, z_meas, yaw_meas`` (timestamp, position and yaw after noise and
faults; the true ones for the state feedback) and, computed afterwards from
the *true* state (independently of the generated code): ``s`` (closest-point parameter,
continued along the flight, unwrapped on closed paths), ``sigma`` (arc length from the point
closest to the start, so ``sigma(0) = 0``, by 4-point Gauss-Legendre between samples),
``sigma_ref = V* t``, ``sigma_error``, ``e1``, ``e2`` (eq. 7 rows 2, 3, or the
yaw-reference frame of Remark 2), ``dyaw`` (yaw minus the
tangent heading or yaw reference, wrapped), ``dist = |P - eta(s)|``, ``sigma_dot =
|eta'| (eta'.V) / (|eta'|^2 - (P - eta).eta'')``, ``speed_error = sigma_dot - V*``,
``tube_ok`` (1 where the closest point is regular, g' < 0); with a controller whose
``gains_summary()`` has ``governor`` (the observer law) also ``v_target`` and ``v_governor``, recorded
from the controller: the target speed ``v_ref`` its step drove the reference to, and the governor's part
of it ``v_t`` (evaluated every ``GOV_EVERY`` samples and held between; V* where the governor is inactive
or the controller is not initialised); ``v_target = v_governor`` times the rejoin factor (R13: 1 within
0.1 m of the path).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from quadpath.control.protocol import ContinuousController, Controller
from quadpath.flight.faults import fault_schedule
from quadpath.flight.plant import Plant
from quadpath.paths.frames import frame_at, wrap_angle
from quadpath.paths.projection import arc_increment, newton
from quadpath.results.timeseries import write_timeseries
from quadpath.results.truth import TRUTH_COLUMNS, truth_columns

BASE_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "yaw", "pitch", "roll", "yaw_rate",
                "pitch_rate", "roll_rate", "ubar1", "rho1", "u2", "rho2",
                "F1", "F2", "F3", "F4", "status", "s_controller",
                "t_meas", "x_meas", "y_meas", "z_meas", "yaw_meas")
DERIVED_COLUMNS = TRUTH_COLUMNS
COLUMNS = BASE_COLUMNS + DERIVED_COLUMNS
"""All columns of a SimulationResult, in CSV order."""

MAX_PLANT_STEP = 1e-3
_POSITION = slice(BASE_COLUMNS.index("x"), BASE_COLUMNS.index("z") + 1)  # rows of the recorded block
_VELOCITY = slice(BASE_COLUMNS.index("vx"), BASE_COLUMNS.index("vz") + 1)


@dataclass
class SimulationResult:
    """Time series (``columns``: name -> 1-D array, see the module docstring) and ``meta``."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}") from None

    def __len__(self) -> int:
        return len(self.columns["t"])

    def state16(self) -> np.ndarray:
        """(N, 16) extended states (plant state and extension) at the recorded samples."""
        return np.stack([self.columns[c] for c in BASE_COLUMNS[1:17]], axis=1)

    def to_csv(self, file) -> None:
        """Write all columns (:data:`COLUMNS` order) as CSV
        (:func:`quadpath.results.timeseries.write_timeseries`)."""
        write_timeseries(self.columns, file, COLUMNS)


def initial_state(path, offset_e1: float = 0.0, offset_e2: float = 0.0, s: float | None = None,
                  yaw_offset: float = 0.0) -> list[float]:
    """Plant state (12,) at rest and level, at ``eta(s) + offset_e1 n1 + offset_e2 n2`` with yaw =
    heading reference + ``yaw_offset``; ``s`` defaults to the start of the path's range."""
    values = {"offset_e1": offset_e1, "offset_e2": offset_e2, "yaw_offset": yaw_offset}
    if s is not None:
        values["s"] = s
    for name, v in values.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ValueError(f"{name}: expected a finite number, got {v!r}")
    s0 = float(path.s_range[0] if s is None else s)
    eta, n1, n2, heading = frame_at(path, s0)
    P = eta + offset_e1 * n1 + offset_e2 * n2
    return [float(P[0]), float(P[1]), float(P[2]), 0.0, 0.0, 0.0,
            heading + float(yaw_offset), 0.0, 0.0, 0.0, 0.0, 0.0]


def _plant_substeps(controller_dt: float, dt: float | None) -> tuple[int, float]:
    if dt is None:
        n = max(1, math.ceil(controller_dt / MAX_PLANT_STEP - 1e-9))
        return n, controller_dt / n
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive plant step in s, got {dt!r}")
    n = round(controller_dt / dt)
    if n < 1 or abs(n * dt - controller_dt) > 1e-9 * controller_dt:
        raise ValueError(f"dt: the controller period {controller_dt:g} s must be a whole number "
                         f"of plant steps, got dt = {dt:g} s")
    return n, controller_dt / n


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="simulate", leave=False)


def simulate(
    path,
    controller: Controller,
    duration: float,
    state0: Sequence[float],
    *,
    plant: Plant | None = None,
    dt: float | None = None,
    mode: str = "sampled",
    noise=None,
    record_every: int = 1,
    progress: bool = False,
    engine: str = "python",
    faults=None,
) -> SimulationResult:
    """Fly ``controller`` on ``plant`` for ``duration`` seconds from ``state0`` (12,).

    ``engine="c"`` flies the sampled loop in C (:mod:`quadpath.flight.engine`, observer-based
    controller only); ``faults`` are ``[[faults]]`` entries (:mod:`quadpath.flight.faults`),
    applied by either engine in sampled mode.

    See the module docstring for the modes and columns. The controller is reset first. Raises
    ValueError naming the argument on bad input; in continuous mode a state feedback that
    leaves the tube of the path (no regular closest point) raises ValueError too.
    """
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: expected a positive time in s, got {duration!r}")
    x0 = [float(v) for v in np.asarray(state0, dtype=float).ravel()]
    if len(x0) != 12 or not all(math.isfinite(v) for v in x0):
        raise ValueError("state0: expected 12 finite numbers (x, y, z, V, yaw, pitch, roll, rates)")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"record_every: expected an integer >= 1, got {record_every!r}")
    if mode not in ("sampled", "continuous"):
        raise ValueError(f'mode: expected "sampled" or "continuous", got {mode!r}')
    measures = getattr(controller, "measures", None)
    if measures not in ("position_yaw", "state"):
        raise ValueError("controller: expected a quadpath.control.protocol.Controller with "
                         f'measures "position_yaw" or "state", got {type(controller).__name__}')
    if controller.path is not path:
        raise ValueError("controller: was built for another path object")
    if plant is None:
        plant = Plant(controller.vehicle, g=controller.g, limit_forces=controller.limit_forces)
    elif not isinstance(plant, Plant):
        raise ValueError(f"plant: expected a quadpath.flight.plant.Plant, got {type(plant)}")
    if engine not in ("python", "c"):
        raise ValueError(f'engine: expected "python" or "c", got {engine!r}')
    if (faults or engine == "c") and mode != "sampled":
        raise ValueError('mode: faults and engine = "c" need mode = "sampled"')
    if noise is not None and not callable(noise):
        raise ValueError("noise: expected a MeasurementNoise (callable (x, y, z, yaw) -> noisy)")
    controller.reset()
    if noise is not None and hasattr(noise, "reset"):
        noise.reset()

    governed = "governor" in controller.gains_summary()
    wall0 = time.perf_counter()
    if mode == "continuous":
        if measures != "state" or not isinstance(controller, ContinuousController):
            raise ValueError('mode: "continuous" needs a state-feedback controller with start, '
                             "control and forces (quadpath.control.protocol.ContinuousController)")
        h = MAX_PLANT_STEP if dt is None else float(dt)
        if not (math.isfinite(h) and 0 < h <= duration):
            raise ValueError(f"dt: expected a positive plant step <= duration, got {dt!r}")
        rows, n_steps = _run_continuous(path, controller, plant, x0, duration, h,
                                        record_every, progress)
        data = _columns(rows)
        controller_dt = None
    else:
        cdt = controller.dt
        if cdt is None:
            raise ValueError("controller: the sampled mode needs a controller with dt")
        substeps, h = _plant_substeps(cdt, dt)
        n_steps = round(duration / cdt)
        schedule = fault_schedule(faults, n_steps, cdt) if faults else None
        if engine == "c":
            from quadpath.flight.engine import fly

            data = fly(controller, plant, x0, n_steps, cdt, substeps, h, noise, schedule, record_every)
        else:
            rows, n_steps = _run_sampled(controller, plant, x0, duration, cdt, substeps, h, noise,
                                         record_every, progress, schedule, governed)
            data = _columns(rows)
        controller_dt = cdt
    wall_loop = time.perf_counter() - wall0

    cols = dict(zip(BASE_COLUMNS, data))
    cols.update(truth_columns(path, cols["t"], data[_POSITION].T, data[_VELOCITY].T, controller.speed,
                              cols["yaw"], cols["s_controller"]))
    if engine == "c":
        from quadpath.flight.engine import engine_controller

        gains = engine_controller(controller).gains_summary()  # the C twin's (its inertia estimate)
    else:
        gains = controller.gains_summary()
    if governed:
        # where and by how much the controller's speed governor lowers V* (objective (5) judges the
        # speed against this target where it is below V*): recorded after BASE_COLUMNS
        cols["v_target"] = data[len(BASE_COLUMNS)]
        cols["v_governor"] = data[len(BASE_COLUMNS) + 1]
    wall = time.perf_counter() - wall0
    statuses, counts = np.unique(cols["status"].astype(int), return_counts=True)
    meta = {
        "mode": mode,
        "duration": duration,
        "dt_plant": h,
        "dt_controller": controller_dt,
        "record_every": record_every,
        "controller": type(controller).__name__,
        "speed": controller.speed,
        "g": controller.g,
        "l": controller.l,
        **gains,
        "vehicle": controller.vehicle.name,
        "plant_vehicle": plant.vehicle.name,
        "plant_mass": plant.vehicle.m,
        "model_mass": controller.vehicle.m,
        "Fmax": plant.fmax,
        "noise": None if noise is None else {"position": getattr(noise, "position", None),
                                             "yaw": getattr(noise, "yaw", None)},
        "steps": n_steps,
        "engine": engine,
        "faults": [] if not faults else [{"type": e[0], "time": e[1], "sample": e[2]} for e in schedule.events],
        "wall_time_s": wall,
        "wall_time_loop_s": wall_loop,
        "real_time_factor": duration / wall if wall > 0 else float("inf"),
        "status_counts": {int(k): int(c) for k, c in zip(statuses, counts)},
    }
    return SimulationResult(columns=cols, meta=meta)


def _columns(rows: list[list[float]]) -> np.ndarray:
    """The recorded rows as one block (len(BASE_COLUMNS), N) (+ 2 rows: v_target, v_governor of a governed
    controller), each column a contiguous row (the C engine records its columns so already)."""
    return np.array(rows, dtype=float).T.copy()


def _run_sampled(controller, plant, x, duration, cdt, substeps, h, noise, record_every, progress,
                 faults=None, governed=False):
    n = round(duration / cdt)
    observer = controller.measures == "position_yaw"
    rows = []
    bar = _progress(progress, n + 1)
    chunk = max(1, (n + 1) // 100)
    steps_plant = plant.steps
    step_ctrl = controller.step
    clip = plant.clip
    for k in range(n + 1):
        t = k * cdt
        if faults is not None:
            x = _fault_plant(faults, k, x, controller)
        if observer:
            yaw = wrap_angle(x[6])
            if faults is not None:
                m = _fault_measure(faults, k, x, yaw, noise)
            elif noise is None:
                m = (t, x[0], x[1], x[2], yaw)
            else:
                m = (t, *noise(x[0], x[1], x[2], yaw))
            F, status = step_ctrl(*m)
        else:
            m = (t, x[0], x[1], x[2], x[6])
            F, status = step_ctrl(t, x)
        if k % record_every == 0:
            s_ctrl = controller.s if controller.initialised else math.nan
            row = [t, *x, *controller.ext_sample, *clip(F), status, s_ctrl, *m]
            if governed:
                row.extend((controller.v_ref, controller.v_t))
            rows.append(row)
        if k == n:
            break
        x = steps_plant(t, x, F, h, substeps)
        if bar is not None and k % chunk == 0:
            bar.update(chunk)
    if bar is not None:
        bar.close()
    return rows, n


def _fault_plant(faults, k: int, x: list[float], controller) -> list[float]:
    """Sample k's plant events of the fault schedule: teleport, then the controller restart."""
    jump = faults.teleport[k]
    if jump.any():
        x = [x[0] + float(jump[0]), x[1] + float(jump[1]), x[2] + float(jump[2]), *x[3:]]
    if faults.restart[k]:
        controller.reset()
    return x


def _fault_measure(faults, k: int, x: list[float], yaw: float, noise) -> tuple[float, ...]:
    """Sample k's measurement (t, x, y, z, yaw): noise, then the offset, then the dropout."""
    m = (x[0], x[1], x[2], yaw) if noise is None else noise(x[0], x[1], x[2], yaw)
    if faults.dropout[k]:
        return (float(faults.clock[k]), math.nan, math.nan, math.nan, math.nan)
    o = faults.offset[k]
    return (float(faults.clock[k]), m[0] + float(o[0]), m[1] + float(o[1]), m[2] + float(o[2]), m[3])


def _run_continuous(path, ctrl, plant, x12, duration, h, record_every, progress):
    n = round(duration / h)
    x = x12 + [0.0, 0.0, 0.0, 0.0]
    s_step = ctrl.start(0.0, x[0:3])
    sigma_step = 0.0
    rows = []
    bar = _progress(progress, n + 1)
    chunk = max(1, (n + 1) // 100)
    clip = plant.clip

    def rhs(t: float, xs: list[float]):
        s = newton(path, xs[0:3], s_step)
        if s is None:
            raise ValueError(f"state: the vehicle left the tube of the path at t = {t:g} s")
        sigma = sigma_step + arc_increment(path, s_step, s)
        U = ctrl.control(t, xs, s, sigma)
        F = clip(ctrl.forces(xs, U))
        d = plant.derivative(t, xs[0:12], F)
        d.extend((xs[13], U[0], xs[15], U[1]))
        return d, F

    for k in range(n + 1):
        t = k * h
        k1, F = rhs(t, x)
        if k % record_every == 0:
            rows.append([t, *x, *F, 0, s_step, t, x[0], x[1], x[2], x[6]])
        if k == n:
            break
        h2 = 0.5 * h
        k2, _ = rhs(t + h2, [a + h2 * b for a, b in zip(x, k1)])
        k3, _ = rhs(t + h2, [a + h2 * b for a, b in zip(x, k2)])
        k4, _ = rhs(t + h, [a + h * b for a, b in zip(x, k3)])
        x = [a + h / 6.0 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        s_new = newton(path, x[0:3], s_step)
        if s_new is None:
            raise ValueError(f"state: the vehicle left the tube of the path at t = {t + h:g} s")
        sigma_step += arc_increment(path, s_step, s_new)
        s_step = s_new
        if bar is not None and k % chunk == 0:
            bar.update(chunk)
    if bar is not None:
        bar.close()
    return rows, n
