"""Closed-loop simulation: the RK4 plant (eqs. 4, 8) with a controller, sampled or continuous.

API (stable; the scenario, CLI and plots build on it)::

    from quadpath.simulate import initial_state, simulate
    x0 = initial_state(path, offset_e1=0.3, offset_e2=0.4)          # at rest, 0.5 m off the path
    result = simulate(path, controller, duration=20.0, state0=x0,
                      plant=None,            # default Plant(controller.vehicle): no mismatch
                      dt=None,               # plant RK4 step; default <= 1 ms dividing controller.dt
                      mode="sampled",        # or "continuous" (StateFeedbackController only)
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
``tube_ok`` (1 where the closest point is regular, g' < 0).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from quadpath.control.controllers import (
    ObserverController,
    StateFeedbackController,
    arc_increment,
    global_search,
    newton_projection,
    wrap_angle,
)
from quadpath.flight.faults import fault_schedule
from quadpath.flight.plant import Plant

BASE_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "yaw", "pitch", "roll", "yaw_rate",
                "pitch_rate", "roll_rate", "ubar1", "rho1", "u2", "rho2",
                "F1", "F2", "F3", "F4", "status", "s_controller",
                "t_meas", "x_meas", "y_meas", "z_meas", "yaw_meas")
DERIVED_COLUMNS = ("s", "sigma", "sigma_ref", "sigma_error", "e1", "e2", "dyaw", "dist",
                   "sigma_dot", "speed_error", "tube_ok")
COLUMNS = BASE_COLUMNS + DERIVED_COLUMNS
"""All columns of a SimulationResult, in CSV order."""

MAX_PLANT_STEP = 1e-3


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
        """Write all columns as CSV with a header line."""
        data = np.stack([self.columns[c] for c in COLUMNS], axis=1)
        np.savetxt(file, data, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.10g")


# --------------------------------------------------------------------------- geometry (numpy)
def _frames(jets: np.ndarray, yaw_ref: np.ndarray | None):
    """Unit tangent, n1, n2 and the heading reference for jets (N, 6, 3) (architecture
    "Regulated outputs"): the tangent frame (eq. 7) or, with yaw_ref (N,), Remark 2's frame."""
    d1 = jets[:, 1, :]
    t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    if yaw_ref is None:
        alpha = np.arctan2(t[:, 1], t[:, 0])
        beta = np.arctan2(t[:, 2], np.hypot(t[:, 0], t[:, 1]))
        ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
        n1 = np.stack([-sa, ca, np.zeros_like(ca)], axis=1)
        n2 = np.stack([-ca * sb, -sa * sb, cb], axis=1)
        return t, n1, n2, alpha
    h = np.stack([-np.sin(yaw_ref), np.cos(yaw_ref), np.zeros_like(yaw_ref)], axis=1)
    n1 = h - np.sum(h * t, axis=1, keepdims=True) * t
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(t, n1)
    return t, n1, n2, yaw_ref


def frame_at(path, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(eta(s), n1, n2, heading reference) of the deviation frame at ``s``."""
    jets = path.jet(np.array([float(s)]))
    yaw_ref = (np.array([path.yaw_jet(float(s))[0]])
               if getattr(path, "has_yaw_reference", False) else None)
    _, n1, n2, heading = _frames(jets, yaw_ref)
    return jets[0, 0], n1[0], n2[0], float(heading[0])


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


def _project_all(path, P: np.ndarray, s_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized Newton for the closest point of every row of P from s_guess."""
    s = s_guess.astype(float).copy()
    for _ in range(40):
        J = path.jet(s)
        r = P - J[:, 0, :]
        g = np.sum(r * J[:, 1, :], axis=1)
        gp = np.sum(r * J[:, 2, :], axis=1) - np.sum(J[:, 1, :] ** 2, axis=1)
        ds = np.where(gp < 0, -g / np.where(gp < 0, gp, -1.0), 0.0)
        s += ds
        if np.all(np.abs(ds) < 1e-12 * (1.0 + np.abs(s))):
            break
    J = path.jet(s)
    r = P - J[:, 0, :]
    gp = np.sum(r * J[:, 2, :], axis=1) - np.sum(J[:, 1, :] ** 2, axis=1)
    return s, (gp < 0)


def _derived(path, cols: dict[str, np.ndarray], speed: float) -> None:
    """Fill the DERIVED_COLUMNS from the true states (see the module docstring)."""
    P = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    V = np.stack([cols["vx"], cols["vy"], cols["vz"]], axis=1)
    guess = cols["s_controller"].copy()
    bad = ~np.isfinite(guess)
    for i in np.flatnonzero(bad):
        found = global_search(path, P[i])
        guess[i] = path.s_range[0] if found is None else found
    s, tube_ok = _project_all(path, P, guess)
    jets = path.jet(s)
    yaw_ref = None
    if getattr(path, "has_yaw_reference", False):
        yaw_ref = np.array([path.yaw_jet(float(si))[0] for si in s])
    _, n1, n2, heading = _frames(jets, yaw_ref)
    r = P - jets[:, 0, :]
    d1, d2 = jets[:, 1, :], jets[:, 2, :]
    speed_sq = np.sum(d1 * d1, axis=1)
    s_dot = np.sum(d1 * V, axis=1) / (speed_sq - np.sum(r * d2, axis=1))
    t = cols["t"]
    cols["s"] = s
    cols["sigma"] = _arc_lengths(path, s)
    cols["sigma_ref"] = speed * (t - t[0])
    cols["sigma_error"] = cols["sigma"] - cols["sigma_ref"]
    cols["e1"] = np.sum(n1 * r, axis=1)
    cols["e2"] = np.sum(n2 * r, axis=1)
    dyaw = cols["yaw"] - heading
    cols["dyaw"] = dyaw - 2.0 * np.pi * np.ceil((dyaw - np.pi) / (2.0 * np.pi))
    cols["dist"] = np.linalg.norm(r, axis=1)
    cols["sigma_dot"] = np.sqrt(speed_sq) * s_dot
    cols["speed_error"] = cols["sigma_dot"] - speed
    cols["tube_ok"] = tube_ok.astype(float)


def _arc_lengths(path, s: np.ndarray) -> np.ndarray:
    """Arc length from s[0] to every s[i], accumulated over consecutive samples by the
    4-point Gauss-Legendre rule (the controller's step 4), vectorized."""
    if s.size < 2:
        return np.zeros_like(s)
    x, w = np.polynomial.legendre.leggauss(4)
    half = 0.5 * np.diff(s)
    mid = 0.5 * (s[1:] + s[:-1])
    nodes = mid[:, None] + half[:, None] * x[None, :]
    d1 = path.jet(nodes.ravel())[:, 1, :]
    speed = np.sqrt(np.sum(d1 * d1, axis=1)).reshape(nodes.shape)
    return np.concatenate(([0.0], np.cumsum(half * (speed @ w))))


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
    controller: ObserverController | StateFeedbackController,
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
    if not isinstance(controller, (ObserverController, StateFeedbackController)):
        raise ValueError("controller: expected an ObserverController or StateFeedbackController")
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

    wall0 = time.perf_counter()
    if mode == "continuous":
        if not isinstance(controller, StateFeedbackController):
            raise ValueError('mode: "continuous" needs a StateFeedbackController (the observer '
                             "controller is a sampled controller)")
        h = MAX_PLANT_STEP if dt is None else float(dt)
        if not (math.isfinite(h) and 0 < h <= duration):
            raise ValueError(f"dt: expected a positive plant step <= duration, got {dt!r}")
        rows, n_steps = _run_continuous(path, controller, plant, x0, duration, h,
                                        record_every, progress)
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

            rows = fly(controller, plant, x0, n_steps, cdt, substeps, h, noise, schedule, record_every)
        else:
            rows, n_steps = _run_sampled(controller, plant, x0, duration, cdt, substeps, h, noise,
                                         record_every, progress, schedule)
        controller_dt = cdt
    wall_loop = time.perf_counter() - wall0

    data = np.array(rows, dtype=float)
    cols = {name: data[:, i].copy() for i, name in enumerate(BASE_COLUMNS)}
    _derived(path, cols, controller.speed)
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
        "gamma": list(controller.gains.gamma if hasattr(controller, "gains") else controller.gamma),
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
    if hasattr(controller, "gains"):
        gains = controller.gains
        meta.update({"k": gains.k, "a": list(gains.a), "N": list(gains.N)})
    return SimulationResult(columns=cols, meta=meta)


def _run_sampled(controller, plant, x, duration, cdt, substeps, h, noise, record_every, progress,
                 faults=None):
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
            rows.append([t, *x, *controller.ext_sample, *clip(F), status, s_ctrl, *m])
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
        s = newton_projection(path, xs[0:3], s_step)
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
        s_new = newton_projection(path, x[0:3], s_step)
        if s_new is None:
            raise ValueError(f"state: the vehicle left the tube of the path at t = {t + h:g} s")
        sigma_step += arc_increment(path, s_step, s_new)
        s_step = s_new
        if bar is not None and k % chunk == 0:
            bar.update(chunk)
    if bar is not None:
        bar.close()
    return rows, n
