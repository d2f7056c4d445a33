"""The observer-based output-feedback law of the paper, made robust: ``U = sat_N[b0^-1 (-sigma^ -
g1 xi~1 - g2 xi^2 - g3 xi^3 - g4 xi^4 + feed-forward)]`` with the order-5 extended observer of each
regulated output (the display after eq. 21; eq. 19 deviations, eq. 20 target dynamics), ending in
rotor forces through the dynamic extension of eq. 10 (:mod:`quadpath.control.extension`).

:class:`ObserverController` measures only ``(t, x, y, z, yaw)`` and runs docs/architecture.md
"Observer-based controller step" exactly; the C ``qp_step``
(derive/templates/controller/quadpath_controller.c.jinja) is its deliberate twin, the same
arithmetic in the same order (tests/test_c_controller.py checks the forces bit for bit).

Beyond the paper (each a measured failure of the paper's law; docs/paper-notes.md): the along-path
reference is feasible and runs on the sample clock (:mod:`quadpath.control.reference`, with the
speed governor), ``b0`` is taken at the reference flight state and scaled by a hover-thrust
estimate (:mod:`quadpath.control.input_gain`), the lumped term of the exact reference flight (its
flat state) is fed forward (:mod:`quadpath.control.feedforward`), samples are gated and persistent
jumps or gaps re-acquire the path bumplessly (:mod:`quadpath.control.gating`), the control is held
while the observer settles after a re-acquisition, and non-finite internal state resets the
controller.
Every degraded mode is a status (``quadpath.derive.contract.STATUS_NAMES``).

Points the architecture leaves open, fixed here and in the C identically:

* step 2: the global search samples ``search_samples`` (512) parameters
  ``s_min + i (s_max - s_min) / n`` (closed path, i < n) or ``/ (n - 1)`` (open path), takes the
  first nearest sample and runs the step-3 Newton from it. Hover forces are ``m g / 4`` per rotor.
* step 3: each Newton iteration evaluates the jet at the current ``s``, fails unless
  ``g' < 0``, updates ``s += -g/g'`` and stops when ``|ds| < 1e-12 (1 + |s|)``; the jet
  used by steps 5 and 7 is then evaluated at the final ``s`` (the next sample's first Newton
  iteration reuses it). ``s`` is never wrapped on closed paths, so the arc length stays continuous.
* step 5: ``wrap(a) = a - 2 pi ceil((a - pi) / (2 pi))`` in (-pi, pi]; non-finite outputs of
  the generated ``deviations`` count as a failed projection (status 2).
* step 6: ``Ad, By0, By1, Bu`` come from :func:`quadpath.control.observer.discretize_foh`;
  ``T, c`` of the zero-innovation case from :func:`quadpath.control.observer.open_loop_matrices`.
* step 7: a singular ``b0`` (zero pivot in the LU with partial pivoting) gives ``U = 0``; ``U``
  entries that are not finite are set to 0.
* step 8: with rotor limits, a force below 0 (or NaN) becomes 0 and one above Fmax becomes Fmax.

The generated ``deviations``, ``normal_form_b`` (step 7d), ``normal_form_q`` (step 7e) and ``nominal_b``
(``normal_form_b``/``_q``: ``normal_form``'s b/q alone, the same operations) are evaluated through
:func:`quadpath.control.compiled.fast_function` (the compiled generated C the C twin runs).
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.control.along_path import AlongPathLQG
from quadpath.control.compiled import fast_function
from quadpath.control.extension import ExtensionForces, check_model, propagate_extension
from quadpath.control.feedforward import path_feedforward
from quadpath.control.gating import JUMP, REJECT, Clock, Gate
from quadpath.control.input_gain import (
    BETA_MAX,
    BETA_MIN,
    AttitudeGainEstimate,
    HoverEstimate,
    default_level,
    reference_state,
    reference_thrust,
    scale_columns,
)
from quadpath.control.linalg import finite, lu_solve4
from quadpath.control.observer import ObserverBank
from quadpath.control.reference import (
    GOV_EVERY,
    GOV_HOLD,
    CrossTrackReference,
    Reference,
    as_heading_rate,
    curvature,
    governor,
    lateral_acceleration_bound,
    rejoin_factor,
    speed_limit,
)
from quadpath.control.tuning import Gains
from quadpath.derive.contract import (
    ROBUST,
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
    STATUS_REACQUIRED,
    STATUS_REJECTED,
    STATUS_STATE_RESET,
    STATUS_TIMESTAMP_FAULT,
)
from quadpath.flight.vehicle import G, Vehicle
from quadpath.paths.frames import wrap_angle
from quadpath.paths.projection import SEARCH_SAMPLES, arc_increment, global_search, newton

N_RESEARCH = ROBUST["N_RESEARCH"][0]
HOLD_K = ROBUST["HOLD_K"][0]
SYNC_K = ROBUST["SYNC_K"][0]
VEL_K = ROBUST["VEL_K"][0]
BLIND_K = ROBUST["BLIND_K"][0]
N_JUMP = ROBUST["N_JUMP"][0]
AP_START = ROBUST["AP_START"][0]
AP_BAND = ROBUST["AP_BAND"][0]
AP_RAMP = ROBUST["AP_RAMP"][0]
AP_NU = ROBUST["AP_NU"][0]
AP_NU_TAU = ROBUST["AP_NU_TAU"][0]
AP_NU_ON = ROBUST["AP_NU_ON"][0]


class ObserverController:
    """The robust realizable output-feedback law (a deliberate twin of the C ``qp_step``),
    docs/architecture.md "Observer-based controller step", measuring only (t, x, y, z, yaw).

    Args:
        path: a quadpath Path (with a yaw reference when ``path.has_yaw_reference``).
        vehicle: the controller's model of the vehicle (mixing, Statement 2, and Fmax).
        gains: :class:`quadpath.control.tuning.Gains` (gamma, a, k, N).
        speed: V* (m/s), the speed the reference accelerates to (the governor may lower it).
        dt: sample time (s).
        g: gravity.
        l: Statement 1's thrust saturation level; None: from the vehicle's thrust/weight
            (:func:`quadpath.control.input_gain.default_level`, 0.7 for both presets).
        pos_limit: measurements with ``|(x, y, z)| > pos_limit`` (m) are rejected (status 1).
        limit_forces: clip the output to [0, vehicle.Fmax] (when the vehicle has Fmax).
        search_samples: samples of the global search (steps 2, 2b, 3).
        max_heading_rate: the governor's heading-rate bound V kappa (rad/s, step 7b); None:
            ``R_MAX`` (4 rad/s, the rigid vehicle of eq. 4; a vehicle with a motor lag needs less,
            :func:`quadpath.adapters.rotorpy.lag.lag_heading_rate`).
        inertia_estimate: estimate the attitude input gain online and scale b0's attitude columns
            by it (default; False: beta = 1, b0 of step 7d unscaled; step 9b, :class:`quadpath.control.input_gain.AttitudeGainEstimate`; beyond the
            paper; the C twin's ``params.inertia_estimate``).

    The observer is propagated at the start of each sample over the previous one with the
    measurement ramping linearly from the previous ``xi~1`` to the current one and the previous
    known input held (first-order hold), so the control uses estimates that have seen the current
    measurement. A bad sample (status 1, 2, 4) propagates the observer with zero innovation.

    ``step(t, x, y, z, yaw) -> (F, status)``; state for inspection: ``s_prev``, ``sigma_acc``,
    ``observer.z`` (4, 5), ``ext``, ``ext_sample``, ``reference.ref`` and ``.snap``, ``v_t``
    (the governed target speed), ``v_ref`` (``v_t`` times the rejoin factor, R13: the target the
    reference is driven to), ``hover.d_f``, ``inertia.beta`` (1 unless ``inertia_estimate``),
    ``ff`` (the path feed-forward), ``F``, ``xi1``, ``U``, ``b0``, ``status``.
    """

    measures = "position_yaw"

    def __init__(self, path, vehicle: Vehicle, gains: Gains, speed: float, dt: float, *,
                 g: float = G, l: float | None = None, pos_limit: float = 1.0e4,
                 limit_forces: bool = True, search_samples: int = SEARCH_SAMPLES,
                 inertia_estimate: bool = True, max_heading_rate: float | None = None) -> None:
        if l is None and isinstance(vehicle, Vehicle):
            l = default_level(vehicle, float(g))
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
        self._normal_form_b = fast_function("normal_form_b" + suffix)
        self._normal_form_q = fast_function("normal_form_q" + suffix)
        self._params = (self.g, self.l)
        self._lg = self.l * self.g
        self._mixer = ExtensionForces(vehicle, self.g, self.l, self.limit_forces)
        self.observer = ObserverBank(gains.a, gains.k, dt)
        self._lqg = AlongPathLQG(gains.kf_s, gains.kc_s, dt) if gains.lqg else None  # R16: beside the law
        self.a_lat = lateral_acceleration_bound(self.g, self.l)
        self.max_heading_rate = as_heading_rate(max_heading_rate)
        self.n_hold = math.floor(HOLD_K / (gains.k * dt) + 0.5)
        self.n_gov_hold = math.floor(GOV_HOLD / (GOV_EVERY * dt) + 0.5)
        self.n_sync = math.floor(SYNC_K / (gains.k * dt) + 0.5)
        self.n_vel = math.floor(VEL_K / (gains.k * dt) + 0.5)
        self._blind_a = dt / (BLIND_K / gains.k)  # R12 averages: time constant BLIND_K / k
        self.n_ap_start = math.floor(AP_START / dt + 0.5)
        self._ap_step = dt / AP_RAMP
        self._nu_a = dt / AP_NU_TAU
        self.reference = Reference(dt)
        self.cross = CrossTrackReference(dt)
        self.hover = HoverEstimate(self.g, self.l, dt)
        self.inertia_estimate = bool(inertia_estimate)
        self.inertia = AttitudeGainEstimate(gains.k, dt)
        self.gate = Gate(self.speed, dt)
        self.clock = Clock(dt)
        lo, hi = path.s_range
        self._period = (hi - lo) if path.closed else None
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (status 3 until the first valid sample)."""
        self.initialised = False
        self.s_prev = self.sigma_acc = self.s = 0.0
        self.observer.reset(np.zeros((4, 5)))
        self.ext = [0.0, 0.0, 0.0, 0.0]
        self.ext_sample = [0.0, 0.0, 0.0, 0.0]
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.xi1 = [0.0] * 4
        self.U = [0.0] * 4
        self.b0 = [0.0] * 16
        self._y_prev = [0.0] * 4
        self._bu_prev = [0.0] * 4
        self._y_start = 0.0
        self._zb = [[0.0, 0.0, 0.0] for _ in range(4)]
        self._e = [0.0] * 5  # R16: the along-path LQG's state against z[0] (AlongPathLQG)
        self.ap_nu = self.gains.nu_s if self.gains.lqg else 0.0  # R16: its mean-square innovation
        self.ap_mix = 0.0
        self.ap_age = 0
        self.reference.reset()
        self.cross.reset()
        self.hover.reset()
        self.inertia.reset()
        self.gate.reset()
        self.clock.reset()
        self.v_t = self.v_ref = self.speed
        self.ff = [0.0] * 4
        self.gov_left = self.gov_hold = self.hold_left = self.sync_left = self.n_fail = 0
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
        """``gamma``, ``k``, ``a``, ``N`` of the gains and the governor's bounds ``a_lat`` and
        ``max_heading_rate`` (for ``SimulationResult.meta``; ``simulate`` adds the governed target speed as ``v_target``);
        with ``inertia_estimate`` also the estimate's current ``beta`` and its projection range."""
        gains = self.gains
        out = {"gamma": list(gains.gamma), "k": gains.k, "a": list(gains.a), "N": list(gains.N),
               "along_path": {"design": "lqg" if gains.lqg else "law", "mix": self.ap_mix},
               "governor": {"a_lat": self.a_lat, "max_heading_rate": self.max_heading_rate}}
        if self.inertia_estimate:
            out["inertia_estimate"] = {"beta": self.inertia.beta, "beta_range": [BETA_MIN, BETA_MAX]}
        return out

    def _hover(self, status: int) -> tuple[tuple, int]:
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.ext_sample = list(self.ext)
        self.status = status
        return self.F, status

    def _yaw_jet(self, s: float) -> list[float] | None:
        return self.path.yaw_jet(s).tolist() if self.yaw_reference else None

    def _xi1(self, P, yaw, sigma, jet, yaw_jet) -> list[float]:
        args = (P, yaw, sigma, jet) if yaw_jet is None else (P, yaw, sigma, jet, yaw_jet)
        (xi1,) = self._deviations(*args)
        return xi1

    def _search(self, P) -> float | None:
        """Global search, unwrapped next to ``s_prev`` on a closed path."""
        s0 = global_search(self.path, P, self.search_samples)
        if s0 is not None and self._period is not None:
            per = self._period
            s0 = s0 + per * math.floor((self.s_prev - s0) / per + 0.5)
        return s0

    def _b0(self, P, yaw, jet, yaw_jet, f, mu) -> list[float]:
        """Step 7d: b at the reference flight state over mu; the nominal b0 if that fails; the
        previous step's b0 if that fails too (as the C twin)."""
        tail = () if yaw_jet is None else (yaw_jet,)
        try:
            x16 = reference_state(P, yaw, f, mu, self.g, self._lg)
            (b_ref,) = self._normal_form_b(x16, 0.0, jet, self._params, *tail)
            b0 = scale_columns(b_ref, mu, self.inertia.beta)
        except (ArithmeticError, ValueError):
            b0 = None
        if b0 is None:
            (b0,) = self._nominal_b(yaw, jet, self._params, *tail)
            if not finite(b0):
                b0 = self.b0
        return b0

    def step(self, t: float, x: float, y: float, z: float, yaw: float) -> tuple[tuple, int]:
        """One sample: measurement in, rotor forces (F1..F4) and status out."""
        path = self.path
        gains = self.gains
        gate = self.gate
        reference = self.reference
        status = STATUS_OK
        first = reacq = reinit = hold = False
        # 1. validate the measurement (t is not used by the law)
        try:
            x, y, z, yaw = float(x), float(y), float(z), float(yaw)
            isfinite = math.isfinite
            valid = (isfinite(x) and isfinite(y) and isfinite(z) and isfinite(yaw)
                     and math.sqrt(x * x + y * y + z * z) <= self.pos_limit)
        except (TypeError, ValueError, OverflowError):
            valid = False
        try:
            t = float(t)
        except (TypeError, ValueError, OverflowError):
            t = math.nan
        # 1a. timestamp check (reported only)
        tfault = self.clock.check(t, self.initialised)
        P = [x, y, z]
        if not valid:
            status = STATUS_BAD_MEASUREMENT
        elif self.initialised:
            # 1b. innovation gate
            verdict = gate.check(P, yaw)
            if verdict == REJECT:
                status = STATUS_REJECTED
            elif verdict == JUMP or gate.gap:
                # warm start from a global search; the observer re-initialises at the measurement;
                # after a persistent jump the control also holds while the observer settles
                reacq = reinit = True
                hold = verdict == JUMP or gate.n_since >= self.n_hold  # a jump, or a gap as long as the hold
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
            # 2b. re-acquisition: warm start at the global search
            s_warm = self.s_prev
            if reacq:
                s0 = self._search(P)
                if s0 is not None:
                    s_warm = s0
            # 3. projection; a global re-search after N_RESEARCH failures
            cache = self._jet_cache
            s_new = newton(path, P, s_warm, cache[1] if cache[0] == s_warm else None)
            if s_new is None and not first:
                self.n_fail += 1
                if self.n_fail >= N_RESEARCH:
                    self.n_fail = 0
                    s0 = self._search(P)
                    if s0 is not None:
                        s_new = newton(path, P, s0)
                        reacq = reinit = hold = s_new is not None
            xi1 = None
            if s_new is not None:
                # 4. arc length increment from s_prev
                s = s_new
                dsigma = arc_increment(path, self.s_prev, s)
                jet = path.jet_flat(s)
                yaw_jet = self._yaw_jet(s)
                sigma = 0.0 if first else self.sigma_acc + dsigma
                # 5. regulated outputs xi~1 against the reference
                xi1 = self._xi1(P, yaw, sigma, jet, yaw_jet)
                xi1[0] = xi1[0] - reference.ref[0]
                xi1[3] = wrap_angle(xi1[3])
                if not finite(xi1):
                    xi1 = None
            if xi1 is None:
                status = STATUS_PROJECTION_FAILED
            else:
                self._jet_cache = (s, jet)
                self.sigma_acc = sigma
                self.n_fail = 0
                gate.good(P, yaw)
                if first:
                    self.initialised = True
                    z0 = np.zeros((4, 5))
                    z0[:, 0] = xi1  # the reference starts at rest with the vehicle
                    self.observer.reset(z0)
                    self._e = [0.0] * 5
                    self.ap_nu = gains.nu_s if gains.lqg else 0.0
                    self.cross.take_over(xi1, z0)  # R14: the cross-track references start at the offset
                    self.ext = [0.0, 0.0, 0.0, 0.0]
                    reference.reset()
                    self.hover.reset()
                    self.v_t = self.v_ref = self.speed
                    self.gov_left = self.gov_hold = self.hold_left = 0
                    # R1b: no along-path feedback until the observer has the vehicle's along-path motion
                    # and the reference takes it over
                    self.sync_left = self.n_vel + self.n_sync
                    self._y_start = xi1[0]
            if first and status != STATUS_OK:
                return self._hover(status)
        good = status == STATUS_OK
        if not good:
            gate.bad()
        # 6. observer over [t_{k-1}, t_k]
        observer = self.observer
        lqg = self._lqg  # R16: the along-path LQG runs beside z[0], its state kept as e against z[0]
        sep = lqg is not None
        if not first:
            if sep:
                zg = lqg.zeta(observer.z[0].tolist(), self._e)  # before the update
            if good and reinit:
                # re-acquisition: position-level estimates to the measurement (bumpless); the reference
                # takes the along-path jump (the path is followed from where the vehicle is found)
                observer.update_open_loop(self._bu_prev)
                d = xi1[0] - float(observer.z[0, 0])
                reference.ref[0] = reference.ref[0] + d
                xi1[0] = xi1[0] - d
                observer.z[:, 0] = xi1
                if sep:  # blind over the sample, then at the re-acquired position as z[0]
                    self._e = lqg.difference(lqg.propagate(zg, self._bu_prev[0]), observer.z[0].tolist())
                    self._e[0] = 0.0
                if hold:
                    self.hold_left = self.n_hold
                    # R16: the law's along-path control through the rejoin (the control is held, then the along-path
                    # feedback waits for the re-sync: bumpless), the LQG again AP_START later
                    self.ap_mix = 0.0
                    self.ap_age = 0
                    if self.sync_left == 0:
                        # R12, R13: after a jump or a gap the along-path channel restarts as at a start in
                        # motion (R1b): its rate from the mean rate of the first samples, then the reference
                        # takes it
                        self.sync_left = self.n_vel + self.n_sync + 1
                        self._y_start = xi1[0]
            elif good:
                observer.update(self._y_prev, xi1, self._bu_prev)
                if sep:
                    zg, r = lqg.update(zg, self._bu_prev[0], xi1[0])
                    self._e = lqg.difference(zg, observer.z[0].tolist())
                    self.ap_nu = self.ap_nu + self._nu_a * (r * r - self.ap_nu)
                # R12: complementary filter of the acceleration, jerk and lumped estimates: their
                # average over BLIND_K / k plus the known input's integral (the blind mode's start)
                a = self._blind_a
                dt = self.dt
                bu = self._bu_prev
                zo = observer.z
                for i in range(4):
                    cb = self._zb[i]
                    c2, c3, c4 = cb
                    cb[2] = c4 + a * (float(zo[i, 4]) - c4)
                    cb[1] = c3 + dt * (c4 + bu[i]) + a * (float(zo[i, 3]) - c3)
                    cb[0] = c2 + dt * c3 + a * (float(zo[i, 2]) - c2)
            else:
                observer.update_open_loop(self._bu_prev)
                # R12: the averaged estimates follow the known input; once blind longer than a
                # persistent jump takes (a dropout), dead reckoning goes on from the averaged acceleration
                # and jerk with the lumped term at 0 (with the path feed-forward the snap-level residual of
                # steady tracking averages 0, a constant force sits at the acceleration level; its noisy
                # average drove the dead reckoning away like t^4: 1 mm noise, 3 s blind, 2-8 m)
                dt = self.dt
                bu = self._bu_prev
                for i in range(4):
                    cb = self._zb[i]
                    c2, c3, c4 = cb
                    cb[0] = c2 + dt * c3
                    cb[1] = c3 + dt * (c4 + bu[i])
                if gate.n_since == N_JUMP + 1:
                    for i in range(4):
                        observer.z[i, 2:5] = (self._zb[i][0], self._zb[i][1], 0.0)
                if sep:
                    self._e = lqg.difference(lqg.propagate(zg, self._bu_prev[0]), observer.z[0].tolist())
                    if gate.n_since == N_JUMP + 1:
                        self._e[2:5] = [0.0, 0.0, 0.0]  # dead reckoning's start: z[0]'s, no gust
            if self.sync_left > 0:
                # R1b: a start in motion (a restart in flight)
                self.sync_left -= 1
                if self.sync_left == self.n_sync and good:
                    # the along-path rate from xi~1's mean rate since the first sample, higher estimates 0
                    rate = (xi1[0] - self._y_start) / (self.n_vel * self.dt)
                    observer.z[0, :] = (xi1[0], rate, 0.0, 0.0, 0.0)
                    self._e = [0.0] * 5
                if self.sync_left == 0:
                    # the reference restarts at the estimated along-path position and speed with no
                    # acceleration or jerk, the observer keeps the rest (ref + z unchanged: bumpless; the
                    # noisy acceleration and jerk estimates stay out of the reference)
                    ref = reference.ref
                    if good:
                        xi1[0] = xi1[0] - float(observer.z[0, 0])
                    for i in range(4):
                        zi = float(observer.z[0, i])
                        if i < 2:
                            ref[i], observer.z[0, i] = ref[i] + zi, 0.0
                        else:
                            ref[i], observer.z[0, i] = 0.0, zi + ref[i]
                    if good:
                        # R13: no faster than the path's curvature allows here (off the path the projection's
                        # rate is 1 / (1 - kappa e) times the vehicle's); the excess stays a speed error
                        cap = speed_limit(curvature(jet), math.inf, self.a_lat, self.max_heading_rate)
                        if ref[1] > cap:
                            observer.z[0, 1] = ref[1] - cap
                            ref[1] = cap
        Z = observer.z.tolist()
        if good:
            yaw_b0 = yaw
            P_b0 = P
        else:
            # bad sample: the estimate stands in for the measurement; dead reckoning along the path
            xi1 = [Z[i][0] for i in range(4)]
            cache = self._jet_cache
            jet = cache[1] if cache[0] == self.s_prev else path.jet_flat(self.s_prev)
            dsig = (reference.ref[0] + xi1[0]) - self.sigma_acc
            s = self.s_prev + dsig / math.sqrt(jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5])
            if math.isfinite(s):
                jet = path.jet_flat(s)
                self._jet_cache = (s, jet)
                self.s_prev = s
                self.sigma_acc = self.sigma_acc + dsig
                P_b0 = jet[0:3]
            else:
                s = self.s_prev
                P_b0 = gate.P_last
            yaw_jet = self._yaw_jet(s)
            heading = yaw_jet[0] if yaw_jet is not None else math.atan2(jet[4], jet[3])
            yaw_b0 = heading + Z[3][0]
        # 7a. the reference flight's specific force; hover-thrust estimate; 7b. governor; 7c. snap
        try:
            f = reference_thrust(jet, reference.ref[1], reference.ref[2], self.g)
        except ArithmeticError:
            f = (math.nan, math.nan, math.nan, math.nan)  # as in C: the state check resets
        mu = self.hover.update(self.ext[0], f[3])
        if self.gov_left == 0:
            try:
                v = governor(path, s, jet, self.speed, self.a_lat, self.max_heading_rate)
            except ArithmeticError:
                v = self.speed
            if v <= self.v_t:  # a lower (or the same) target: taken, and held GOV_HOLD from now
                self.v_t = v
                self.gov_hold = self.n_gov_hold
            elif self.gov_hold > 0:
                self.gov_hold -= 1
            else:
                self.v_t = v
            self.gov_left = GOV_EVERY
        self.gov_left -= 1
        # R13: the reference slows towards rest while the vehicle is far off the path
        self.v_ref = self.v_t * rejoin_factor(xi1[1], xi1[2])
        snap = reference.set_snap(self.v_ref)
        # 7d. b0 at the reference flight state; 7e. path feed-forward
        b0 = self._b0(P_b0, yaw_b0, jet, yaw_jet, f, mu)
        ff = path_feedforward(self._normal_form_q, jet, yaw_jet, reference.ref, snap, self._params)
        # 7f. U = sat_N(b0^-1 (w + ff)), held at 0 while the observer settles
        g1, g2, g3, g4 = gains.gamma
        cross = self.cross
        snaps = cross.set_snaps()  # R14: e1, e2 against the cross-track references, their snaps fed forward
        w = [-Z[0][4] - g1 * xi1[0] - g2 * Z[0][1] - g3 * Z[0][2] - g4 * Z[0][3]]
        if sep:
            # R16: in nominal flight the along-path control moves from the law's to the LQG's: AP_START after
            # the first sample or a rejoin, while beta says the model's inertia holds and the innovation the
            # sensor's design noise; any degraded sample, hold or re-sync is flown with the law's alone
            wg = lqg.control(lqg.zeta(Z[0], self._e))
            if self.ap_age < self.n_ap_start:
                self.ap_age += 1
            if (good and not reinit and self.hold_left == 0 and self.sync_left == 0
                    and self.ap_age >= self.n_ap_start and abs(self.inertia.beta - 1.0) <= AP_BAND
                    and self.ap_nu <= AP_NU * gains.nu_s):
                if self.ap_nu <= AP_NU_ON * gains.nu_s:  # rising only while the LQG's model fits
                    self.ap_mix = min(1.0, self.ap_mix + self._ap_step)
            else:
                self.ap_mix = 0.0
            w[0] = w[0] + self.ap_mix * (wg - w[0])
        for i in (1, 2):
            r = cross.rc[i - 1]
            w.append(((((-Z[i][4] + snaps[i - 1]) - g1 * (xi1[i] - r[0])) - g2 * (Z[i][1] - r[1]))
                      - g3 * (Z[i][2] - r[2])) - g4 * (Z[i][3] - r[3]))
        w.append(-Z[3][4] - g1 * xi1[3] - g2 * Z[3][1] - g3 * Z[3][2] - g4 * Z[3][3])
        if self.sync_left > 0:
            w[0] = 0.0  # R1b: the start, along-path feedback off
        wf = [w[0] + ff[0], w[1] + ff[1], w[2] + ff[2], w[3] + ff[3]]
        v = None
        if self.hold_left > 0:
            self.hold_left -= 1
        else:
            v = lu_solve4(b0, wf)
        if v is None:
            v = [0.0] * 4
        N = gains.N
        U = []
        for i in range(4):
            ui = N[i] * math.tanh(v[i] / N[i])
            U.append(ui if math.isfinite(ui) else 0.0)
        # 8. forces from the extension state before its update
        F = self._mixer.from_extension(self.ext, U[2], U[3])
        # 9. the observer's known input, extension and reference over [t_k, t_{k+1}]
        bu = [b0[i] * U[0] + b0[i + 4] * U[1] + b0[i + 8] * U[2] + b0[i + 12] * U[3]
              for i in range(4)]
        bu = [bu[0] - ff[0], bu[1] - ff[1], bu[2] - ff[2], bu[3] - ff[3]]
        self._y_prev, self._bu_prev = list(xi1), bu
        if self.inertia_estimate and good and not reinit and not first:
            # 9b. attitude input-gain estimate (beyond the paper): beta for the next b0
            self.inertia.update(lu_solve4(b0, [Z[i][4] for i in range(4)]), U)
        self.ext_sample = list(self.ext)
        propagate_extension(self.ext, U[0], U[1], self.dt)
        reference.propagate()
        cross.propagate()
        if good:
            self.s_prev = s
            if reacq:
                status = STATUS_REACQUIRED
            elif tfault:
                status = STATUS_TIMESTAMP_FAULT
        self.s = s
        self.xi1, self.U, self.b0, self.F, self.status, self.ff = xi1, U, b0, F, status, ff
        # 10. non-finite internal state: reported and reset
        if not (finite(observer.z.ravel().tolist()) and finite(self.ext) and finite(reference.ref)
                and finite(cross.rc[0] + cross.rc[1])
                and finite((self.hover.d_f, self.v_t, self.v_ref, self.sigma_acc, self.s_prev))
                and (not self.inertia_estimate or finite(self.inertia.state()))
                and finite(self._y_prev) and finite(bu) and finite(self._zb[0] + self._zb[1] + self._zb[2] + self._zb[3])
                and finite(self._e) and finite((self.ap_mix, self.ap_nu))):
            self.reset()
            return self._hover(STATUS_STATE_RESET)
        return F, status
