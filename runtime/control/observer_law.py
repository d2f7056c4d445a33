"""The paper's realizable output-feedback law: ``U = sat_N[b(0, phi)^-1 (-sigma^ - g1 xi~1 -
g2 xi^2 - g3 xi^3 - g4 xi^4)]`` with the order-5 extended observer of each regulated output
(the display after eq. 21; eq. 19 deviations, eq. 20 target dynamics), ending in rotor forces.

It acts through the dynamic extension of eq. 10 (:mod:`quadpath.control.extension`); the
along-path reference is ``sigma*(t) = sigma(0) + V* (t - t0)`` with ``sigma`` the arc length
flown since the first sample (so ``sigma(0) = 0``), ``xi2* = (V*, 0, 0, 0)``,
``xi3* = xi4* = 0`` (eq. 19 with the reference corrected to a point moving at V*).

:class:`ObserverController` measures only ``(t, x, y, z, yaw)`` and runs docs/architecture.md
"Observer-based controller step" exactly; the C ``qp_step``
(derive/templates/controller/quadpath_controller.c.jinja) is its deliberate twin, the same
arithmetic in the same order (tests/test_c_controller.py checks the forces bit for bit). Points the
architecture leaves open, fixed here and in the C identically:

* step 1: ``|position|`` is the Euclidean norm; ``t`` must be finite too.
* step 2: the global search samples ``search_samples`` (512) parameters
  ``s_min + i (s_max - s_min) / n`` (closed path, i < n) or ``/ (n - 1)`` (open path), takes the
  first nearest sample and runs the step-3 Newton from it; then steps 3-5 run as for any sample
  (warm start at that s), with ``sigma`` forced to 0 and ``t0 = t``. If the search fails the
  output is hover with status 2 and the controller stays uninitialised; an invalid first sample
  gives hover with status 3. Hover forces are ``m g / 4`` per rotor.
* step 3: each Newton iteration evaluates the jet at the current ``s``, fails unless
  ``g' < 0``, updates ``s += -g/g'`` and stops when ``|ds| < 1e-12 (1 + |s_new|)``; the jet
  used by steps 5 and 6 is then evaluated at the final ``s`` (the next sample's first Newton
  iteration reuses it: same ``s``, same numbers). ``s`` is never wrapped on closed paths
  (paths accept any real ``s``), so the arc length of step 4 stays continuous.
* step 5: ``wrap(a) = a - 2 pi ceil((a - pi) / (2 pi))`` in (-pi, pi]; non-finite outputs of
  the generated ``deviations`` count as a failed projection (status 2).
* step 6: ``Ad, By0, By1, Bu`` come from :func:`quadpath.control.observer.discretize_foh`, which
  evaluates the step's ``expm`` in scaled coordinates (algebraically the same matrices,
  accurate for large k); ``T, c`` of the zero-innovation case from
  :func:`quadpath.control.observer.open_loop_matrices`.
* step 7: ``b0`` is taken at the measured yaw; a singular ``b0`` (zero pivot in the LU with
  partial pivoting) gives ``U = 0``; ``U`` entries that are not finite are set to 0.
* step 8: with rotor limits, a force below 0 (or NaN) becomes 0 and one above Fmax becomes Fmax.
* step 10: on status 1 or 2 the jet and ``b0`` are taken at ``s_prev`` with yaw
  ``alpha(s_prev) + z[3][0]`` (``phi_ref(s_prev) + z[3][0]`` with a yaw reference), after the
  zero-innovation propagation of step 6; ``s_prev`` is kept.

The generated ``deviations`` and ``nominal_b`` are evaluated through
:func:`quadpath.control.compiled.fast_function` (the same operations as the generated C).
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.control.compiled import fast_function
from quadpath.control.extension import ExtensionForces, check_model, propagate_extension
from quadpath.control.linalg import lu_solve4
from quadpath.control.observer import ObserverBank
from quadpath.control.protocol import (
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
)
from quadpath.control.tuning import Gains
from quadpath.flight.vehicle import G, Vehicle
from quadpath.paths.frames import wrap_angle
from quadpath.paths.projection import SEARCH_SAMPLES, arc_increment, global_search, newton


class ObserverController:
    """The paper's realizable output-feedback law (the saturated control with the extended
    observers; a deliberate twin of the C ``qp_step``),
    docs/architecture.md "Observer-based controller step", measuring only (t, x, y, z, yaw).

    Args:
        path: a quadpath Path (with a yaw reference when ``path.has_yaw_reference``).
        vehicle: the controller's model of the vehicle (mixing, Statement 2, and Fmax).
        gains: :class:`quadpath.control.tuning.Gains` (gamma, a, k, N).
        speed: V* (m/s).
        dt: sample time (s).
        g, l: gravity and the thrust saturation level of Statement 1.
        pos_limit: measurements with ``|(x, y, z)| > pos_limit`` (m) are rejected (status 1).
        limit_forces: clip the output to [0, vehicle.Fmax] (when the vehicle has Fmax).
        search_samples: samples of the first-sample global search (step 2).

    The observer is propagated at the start of each sample over the previous one, with the
    measurement ramping linearly from the previous ``xi~1`` to the current one and the previous
    ``b0 U`` held (first-order hold, :func:`quadpath.control.observer.discretize_foh`), so the control
    uses estimates that have seen the current measurement (no one-sample delay). The update is
    exact for a measurement that is linear between samples, stable for every ``k dt`` and
    closes the loop up to ``k dt`` of about 0.5 (tests/test_closed_loop.py). A bad sample
    propagates the observer with zero innovation (architecture step 6).

    ``step(t, x, y, z, yaw) -> (F, status)``; the state is public for inspection: ``s_prev``,
    ``sigma_acc``, ``t0``, ``observer.z`` (4, 5), ``ext`` (ubar1, rho1, u2, rho2; after the
    last update), ``ext_sample`` (the extension the last forces came from), ``F``,
    ``xi1`` (the measurement used, or the estimate ``z[:, 0]`` on a bad sample; the next step's
    ``y_prev``), ``U``, ``b0`` (column-major 16; ``b0 U`` is the next step's ``bu_prev``),
    ``status``.
    """

    measures = "position_yaw"

    def __init__(self, path, vehicle: Vehicle, gains: Gains, speed: float, dt: float, *,
                 g: float = G, l: float = 0.5, pos_limit: float = 1.0e4,
                 limit_forces: bool = True, search_samples: int = SEARCH_SAMPLES) -> None:
        self.speed, self.g, self.l = check_model(path, vehicle, speed, g, l)
        if not isinstance(gains, Gains):
            raise ValueError(f"gains: expected quadpath.control.tuning.Gains, got {type(gains)}")
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: expected a positive sample time in s, got {dt!r}")
        pos_limit = float(pos_limit)
        if not pos_limit > 0:
            raise ValueError(f"pos_limit: expected a positive distance in m, got {pos_limit!r}")
        if int(search_samples) < 2:
            raise ValueError(f"search_samples: expected an integer >= 2, got {search_samples!r}")
        self.path, self.vehicle, self.gains, self.dt = path, vehicle, gains, dt
        self.pos_limit = pos_limit
        self.search_samples = int(search_samples)
        self.limit_forces = bool(limit_forces)
        self.yaw_reference = bool(getattr(path, "has_yaw_reference", False))
        suffix = "_yawref" if self.yaw_reference else ""
        self._deviations = fast_function("deviations" + suffix)
        self._nominal_b = fast_function("nominal_b" + suffix)
        self._params = (self.g, self.l)
        self._mixer = ExtensionForces(vehicle, self.g, self.l, self.limit_forces)
        self.observer = ObserverBank(gains.a, gains.k, dt)
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (status 3 until the first valid sample)."""
        self.initialised = False
        self.s_prev = self.sigma_acc = self.t0 = self.s = 0.0
        self.observer.reset(np.zeros((4, 5)))
        self.ext = [0.0, 0.0, 0.0, 0.0]
        self.ext_sample = [0.0, 0.0, 0.0, 0.0]
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.xi1 = [0.0] * 4
        self.U = [0.0] * 4
        self.b0 = [0.0] * 16
        self._y_prev = [0.0] * 4
        self._bu_prev = [0.0] * 4
        self.status = STATUS_NOT_INITIALISED
        self._jet_cache: tuple[float | None, list[float]] = (None, [])

    @property
    def sigma(self) -> float:
        """Arc length at the last valid sample (``sigma_acc``)."""
        return self.sigma_acc

    @property
    def z(self) -> np.ndarray:
        """Observer state (4, 5) after the last step."""
        return self.observer.z

    def gains_summary(self) -> dict:
        """``gamma``, ``k``, ``a``, ``N`` of the gains (for ``SimulationResult.meta``)."""
        gains = self.gains
        return {"gamma": list(gains.gamma), "k": gains.k, "a": list(gains.a), "N": list(gains.N)}

    def _hover(self, status: int) -> tuple[tuple, int]:
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.ext_sample = list(self.ext)
        self.status = status
        return self.F, status

    def _yaw_jet(self, s: float) -> list[float] | None:
        return self.path.yaw_jet(s).tolist() if self.yaw_reference else None

    def _xi1(self, P, yaw, sigma, jet, yaw_jet) -> list[float] | None:
        args = (P, yaw, sigma, jet) if yaw_jet is None else (P, yaw, sigma, jet, yaw_jet)
        try:
            (xi1,) = self._deviations(*args)
        except (ArithmeticError, ValueError):
            return None
        return xi1

    def step(self, t: float, x: float, y: float, z: float, yaw: float) -> tuple[tuple, int]:
        """One sample: measurement in, rotor forces (F1..F4) and status out."""
        path = self.path
        gains = self.gains
        P = [x, y, z]
        status = STATUS_OK
        first = False
        # 1. validate the measurement
        try:
            t, x, y, z, yaw = float(t), float(x), float(y), float(z), float(yaw)
            isfinite = math.isfinite
            valid = (isfinite(t) and isfinite(x) and isfinite(y) and isfinite(z) and isfinite(yaw)
                     and math.sqrt(x * x + y * y + z * z) <= self.pos_limit)
        except (TypeError, ValueError, OverflowError):
            valid = False
        if not valid:
            status = STATUS_BAD_MEASUREMENT
        P = [x, y, z] if valid else P
        s = self.s_prev
        if not self.initialised:
            # 2. first valid sample: global search
            if status != STATUS_OK:
                return self._hover(STATUS_NOT_INITIALISED)
            s0 = global_search(path, P, self.search_samples)
            if s0 is None:
                return self._hover(STATUS_PROJECTION_FAILED)
            self.s_prev = s0
            first = True
        if status == STATUS_OK:
            # 3. projection warm-started at s_prev; 4. arc length increment
            cache = self._jet_cache
            s_new = newton(path, P, self.s_prev,
                                      cache[1] if cache[0] == self.s_prev else None)
            xi1 = None
            if s_new is not None:
                s = s_new
                dsigma = arc_increment(path, self.s_prev, s)
                jet = path.jet(s).ravel().tolist()
                yaw_jet = self._yaw_jet(s)
                sigma = 0.0 if first else self.sigma_acc + dsigma
                # 5. regulated outputs xi~1
                xi1 = self._xi1(P, yaw, sigma, jet, yaw_jet)
                if xi1 is not None:
                    if first:
                        self.t0 = t
                    xi1[0] = xi1[0] - self.speed * (t - self.t0)
                    xi1[3] = wrap_angle(xi1[3])
                    if not (math.isfinite(xi1[0]) and math.isfinite(xi1[1])
                            and math.isfinite(xi1[2]) and math.isfinite(xi1[3])):
                        xi1 = None
            if xi1 is None:
                status = STATUS_PROJECTION_FAILED
            else:
                self._jet_cache = (s, jet)
                self.sigma_acc = sigma
                if first:
                    self.initialised = True
                    z0 = np.zeros((4, 5))
                    z0[:, 0] = xi1
                    z0[0, 1] = -self.speed  # vehicle assumed at rest
                    self.observer.reset(z0)
                    self.ext = [0.0, 0.0, 0.0, 0.0]
            if first and status != STATUS_OK:
                return self._hover(status)
        # 6. observer over [t_{k-1}, t_k]: measurement ramping from y_prev to xi~1 (first-order
        #    hold), b0 U of the previous sample held; zero innovation on a bad sample
        if not first:
            if status == STATUS_OK:
                self.observer.update(self._y_prev, xi1, self._bu_prev)
            else:
                self.observer.update_open_loop(self._bu_prev)
        Z = self.observer.z.tolist()
        if status == STATUS_OK:
            yaw_b0 = yaw
        else:
            # 10. bad sample: the estimate stands in for the measurement, frame at s_prev
            s = self.s_prev
            xi1 = [Z[i][0] for i in range(4)]
            cache = self._jet_cache
            jet = cache[1] if cache[0] == s else path.jet(s).ravel().tolist()
            yaw_jet = self._yaw_jet(s)
            heading = yaw_jet[0] if yaw_jet is not None else math.atan2(jet[4], jet[3])
            yaw_b0 = heading + Z[3][0]
        # 7. control U = sat_N(b0^-1 w)
        g1, g2, g3, g4 = gains.gamma
        w = [-Z[i][4] - g1 * xi1[i] - g2 * Z[i][1] - g3 * Z[i][2] - g4 * Z[i][3] for i in range(4)]
        try:
            args = (yaw_b0, jet, self._params) if yaw_jet is None else (yaw_b0, jet, self._params, yaw_jet)
            (b0,) = self._nominal_b(*args)
        except (ArithmeticError, ValueError):
            b0 = [0.0] * 16
        v = lu_solve4(b0, w)
        if v is None:
            v = [0.0] * 4
        N = gains.N
        U = []
        for i in range(4):
            ui = N[i] * math.tanh(v[i] / N[i])
            U.append(ui if math.isfinite(ui) else 0.0)
        # 8. forces from the extension state before its update
        F = self._mixer.from_extension(self.ext, U[2], U[3])
        # 9. extension over [t_k, t_{k+1}] (exact ZOH); store y_prev and bu_prev for step 6
        bu = [b0[i] * U[0] + b0[i + 4] * U[1] + b0[i + 8] * U[2] + b0[i + 12] * U[3]
              for i in range(4)]
        self._y_prev, self._bu_prev = list(xi1), bu
        self.ext_sample = list(self.ext)
        propagate_extension(self.ext, U[0], U[1], self.dt)
        if status == STATUS_OK:
            self.s_prev = s
        self.s = s
        self.xi1, self.U, self.b0, self.F, self.status = xi1, U, b0, F, status
        return F, status
