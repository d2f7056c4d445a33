"""Controllers: state feedback (eq. 21) and the observer-based law (eq. U_sat), ending in rotor forces.

Both controllers act through the dynamic extension of Statement 1 (eq. 10),
``ubar1'' = v1``, ``u2'' = v2``, ``u3 = v3``, ``u4 = v4`` with ``u1 = l g tanh(ubar1 / (l g))``,
and turn ``(u1, u2, u3, u4)`` into rotor forces with Statement 2,
``F = A^T M^-1 (u1 + g, u2, u3, u4) / 4`` (clipped to ``[0, Fmax]`` when the vehicle has
rotor limits). The along-path reference is ``sigma*(t) = sigma(0) + V* (t - t0)`` with
``sigma`` the arc length flown since the first sample (so ``sigma(0) = 0``),
``xi2* = (V*, 0, 0, 0)``, ``xi3* = xi4* = 0`` (eq. 19 as corrected in paper-notes).

:class:`StateFeedbackController` (eq. 21) measures the full plant state and uses the exact
``q`` and ``b`` of ``quadpath.normal_form``:
``U = b^-1 (-q - g1 xi~1 - g2 xi~2 - g3 xi~3 - g4 xi~4)``. Use it sampled (``step``, zero-order
hold, extension propagated exactly) or inside the integrator (``control`` + ``forces``,
:func:`quadpath.simulate.simulate` with ``mode="continuous"``).

:class:`ObserverController` is the realizable law: it measures only ``(t, x, y, z, yaw)`` and
runs docs/architecture.md "Observer-based controller step" exactly; the C ``qp_step``
(derive/templates/controller/quadpath_controller.c.jinja) does the same arithmetic. Points the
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

The generated ``deviations`` and ``nominal_b`` (and ``normal_form``) are evaluated here through
:func:`fast_function`, which turns the serialized CasADi SX graph (generated/functions/*.casadi)
into straight-line Python: the same operations in the same order as the generated C, at a few
microseconds per call instead of tens through CasADi's Python call layer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import cache

import casadi as ca
import numpy as np
from quadpath.control.observer import ObserverBank
from quadpath.control.protocol import (
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
)
from quadpath.control.tuning import Gains
from quadpath.flight.vehicle import G, Mixing, Vehicle
from quadpath.normal_form import generated_function
from quadpath.paths.frames import wrap_angle
from quadpath.paths.projection import SEARCH_SAMPLES, arc_increment, global_search, newton

# --------------------------------------------------------------------------- generated functions
_UNARY = {
    ca.OP_NEG: "-{0}", ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "2.0 * {0}", ca.OP_SQRT: "sqrt({0})",
    ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})", ca.OP_TANH: "tanh({0})",
    ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_FABS: "fabs({0})",
    ca.OP_INV: "1.0 / {0}", ca.OP_ASSIGN: "{0}", ca.OP_ATAN: "atan({0})",
    ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})",
}
_BINARY = {
    ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}", ca.OP_DIV: "{0} / {1}",
    ca.OP_ATAN2: "atan2({0}, {1})", ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})",
}


def python_from_sx(f: ca.Function) -> Callable:
    """Straight-line Python for a CasADi SX Function (its instruction list, in order).

    Inputs with one entry are passed as floats, the others as flat sequences (CasADi's
    column-major order); every output is returned as a dense flat list in column-major order.
    Math errors (sqrt of a negative, division by zero) raise ArithmeticError/ValueError where C
    would produce NaN or Inf.
    """
    if not f.is_a("SXFunction"):
        raise ValueError(f"f: expected an SXFunction, got {f.class_name()}")
    for i in range(f.n_in()):
        if f.nnz_in(i) != f.numel_in(i):
            raise ValueError(f"f: input {f.name_in(i)} is sparse; only dense inputs are supported")
    out_index = []
    for i in range(f.n_out()):
        sp = f.sparsity_out(i)
        rows, cols = sp.get_triplet()
        out_index.append([r + sp.size1() * c for r, c in zip(rows, cols)])
    scalar = [f.nnz_in(i) == 1 for i in range(f.n_in())]
    lines = [f"def {f.name()}({', '.join(f'a{i}' for i in range(f.n_in()))}):"]
    for i in range(f.n_out()):
        lines.append(f"    r{i} = [0.0] * {f.numel_out(i)}")
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins = f.instruction_input(k)
        outs = f.instruction_output(k)
        if op == ca.OP_INPUT:
            src = f"a{ins[0]}" if scalar[ins[0]] else f"a{ins[0]}[{ins[1]}]"
            lines.append(f"    w{outs[0]} = {src}")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    r{outs[0]}[{out_index[outs[0]][outs[1]]}] = w{ins[0]}")
        elif op == ca.OP_CONST:
            lines.append(f"    w{outs[0]} = {float(f.instruction_constant(k))!r}")
        elif op in _UNARY:
            lines.append(f"    w{outs[0]} = " + _UNARY[op].format(f"w{ins[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{outs[0]} = " + _BINARY[op].format(f"w{ins[0]}", f"w{ins[1]}"))
        else:
            raise ValueError(f"f: operation {op} at instruction {k} is not supported")
    lines.append(f"    return {', '.join(f'r{i}' for i in range(f.n_out()))}"
                 + ("," if f.n_out() == 1 else ""))
    namespace = {name: getattr(math, name) for name in
                 ("sqrt", "sin", "cos", "tan", "tanh", "exp", "log", "fabs", "atan", "asin",
                  "acos", "atan2", "pow")}
    code = compile("\n".join(lines), f"<generated {f.name()}>", "exec")
    exec(code, namespace)  # noqa: S102 - our own code, built from the serialized graph above
    return namespace[f.name()]


@cache
def fast_function(name: str) -> Callable:
    """The generated function ``name`` (manifest name, e.g. "deviations", "nominal_b_yawref")
    as straight-line Python (:func:`python_from_sx`)."""
    return python_from_sx(generated_function(name))


# --------------------------------------------------------------------------- small helpers
def sat(u: float, N: float) -> float:
    """Smooth saturation ``sat_N(u) = N tanh(u / N)``."""
    return N * math.tanh(u / N)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def lu_solve4(b_colmajor: Sequence[float], w: Sequence[float]) -> list[float] | None:
    """Solve ``b x = w`` for a 4x4 ``b`` given column-major (CasADi layout) by LU with partial
    pivoting (first largest pivot), the C controller's ``qp_lu_solve``; None if singular."""
    b = b_colmajor
    A = [[b[0], b[4], b[8], b[12]], [b[1], b[5], b[9], b[13]],
         [b[2], b[6], b[10], b[14]], [b[3], b[7], b[11], b[15]]]
    x = [w[0], w[1], w[2], w[3]]
    for k in range(4):
        p = k
        best = abs(A[k][k])
        for i in range(k + 1, 4):
            v = abs(A[i][k])
            if v > best:
                best = v
                p = i
        if not (best > 0.0 and best != math.inf):
            return None
        if p != k:
            A[k], A[p] = A[p], A[k]
            x[k], x[p] = x[p], x[k]
        rk = A[k]
        pivot = rk[k]
        xk = x[k]
        for i in range(k + 1, 4):
            ri = A[i]
            f = ri[k] / pivot
            ri[k] = f
            for j in range(k + 1, 4):
                ri[j] -= f * rk[j]
            x[i] -= f * xk
    x3 = x[3] / A[3][3]
    r2 = A[2]
    x2 = (x[2] - r2[3] * x3) / r2[2]
    r1 = A[1]
    x1 = (x[1] - r1[2] * x2 - r1[3] * x3) / r1[1]
    r0 = A[0]
    x0 = (x[0] - r0[1] * x1 - r0[2] * x2 - r0[3] * x3) / r0[0]
    return [x0, x1, x2, x3]


def _check_common(path, vehicle, speed, g, l):
    if not (hasattr(path, "jet") and hasattr(path, "s_range")):
        raise ValueError("path: expected a quadpath.paths.curves.Path")
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle: expected a quadpath.flight.vehicle.Vehicle, got {type(vehicle)}")
    speed = float(speed)
    if not math.isfinite(speed):
        raise ValueError(f"speed: expected a finite V* in m/s, got {speed!r}")
    g = float(g)
    if not (math.isfinite(g) and g > 0):
        raise ValueError(f"g: expected a positive finite number, got {g!r}")
    l = float(l)
    if not 0.0 < l < 1.0:
        raise ValueError(f"l: expected the thrust saturation level in (0, 1), got {l!r}")
    return speed, g, l


class _ForceMixer:
    """Statement 2 (:class:`quadpath.flight.vehicle.Mixing`) with the controller's model of the
    vehicle, plus the rotor limits."""

    def __init__(self, vehicle: Vehicle, g: float, l: float, limit_forces: bool) -> None:
        self._forces = Mixing(vehicle).forces
        self.fmax = vehicle.Fmax if limit_forces else None
        self.g = g
        self.lg = l * g

    def forces(self, u1: float, u2: float, u3: float, u4: float) -> tuple[float, float, float, float]:
        """``F = A^T M^-1 (u1 + g, u2, u3, u4) / 4``, clipped to [0, Fmax] (NaN -> 0)."""
        F = self._forces(u1 + self.g, u2, u3, u4)
        fmax = self.fmax
        if fmax is None:
            return F
        f1, f2, f3, f4 = F
        return (min(f1, fmax) if f1 >= 0.0 else 0.0, min(f2, fmax) if f2 >= 0.0 else 0.0,
                min(f3, fmax) if f3 >= 0.0 else 0.0, min(f4, fmax) if f4 >= 0.0 else 0.0)

    def from_extension(self, ext: Sequence[float], u3: float, u4: float) -> tuple:
        """Forces from the extension state (ubar1, rho1, u2, rho2) and u3 = v3, u4 = v4."""
        return self.forces(self.lg * math.tanh(ext[0] / self.lg), ext[2], u3, u4)


def _propagate_extension(ext: list[float], v1: float, v2: float, dt: float) -> None:
    """Exact zero-order-hold update of the double integrators of eq. 10 (step 9)."""
    ext[0] += ext[1] * dt + v1 * dt * dt / 2.0
    ext[1] += v1 * dt
    ext[2] += ext[3] * dt + v2 * dt * dt / 2.0
    ext[3] += v2 * dt


# --------------------------------------------------------------------------- observer-based law
class ObserverController:
    """The paper's realizable output-feedback law (eq. U_sat with the extended observers),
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
        self.speed, self.g, self.l = _check_common(path, vehicle, speed, g, l)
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
        self._mixer = _ForceMixer(vehicle, self.g, self.l, self.limit_forces)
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
        _propagate_extension(self.ext, U[0], U[1], self.dt)
        if status == STATUS_OK:
            self.s_prev = s
        self.s = s
        self.xi1, self.U, self.b0, self.F, self.status = xi1, U, b0, F, status
        return F, status


# --------------------------------------------------------------------------- state feedback
class StateFeedbackController:
    """Eq. 21 with the exact q and b (Delta = 0): ``U = b^-1 (-q - sum_i g_i xi~_i)``.

    Args:
        path, vehicle, speed, g, l, limit_forces: as for :class:`ObserverController`.
        gains: :class:`quadpath.control.tuning.Gains` or just ``gamma = (g1, g2, g3, g4)``.
        dt: sample time (s) for the sampled use (``step``); ignored in continuous mode.

    Sampled use: ``step(t, state12) -> (F, status)`` projects the true position (warm-started
    Newton, global search at the first call), accumulates sigma (Gauss-Legendre), evaluates
    eq. 21 at the extended state ``(state12, ext)``, returns the forces from the extension
    *before* its exact ZOH update (as the observer controller does).
    Continuous use (the simulator integrates ``ext`` with the plant): :meth:`control` and
    :meth:`forces`.
    """

    measures = "state"

    def __init__(self, path, vehicle: Vehicle, gains, speed: float, dt: float | None = None, *,
                 g: float = G, l: float = 0.5, limit_forces: bool = True,
                 search_samples: int = SEARCH_SAMPLES) -> None:
        self.speed, self.g, self.l = _check_common(path, vehicle, speed, g, l)
        gamma = gains.gamma if isinstance(gains, Gains) else gains
        gamma = tuple(float(v) for v in np.asarray(gamma, dtype=float).ravel())
        if len(gamma) != 4 or not _finite(*gamma):
            raise ValueError(f"gains: expected Gains or gamma = (g1, g2, g3, g4), got {gains!r}")
        if np.any(np.roots([1.0, gamma[3], gamma[2], gamma[1], gamma[0]]).real >= 0):
            raise ValueError(f"gains: p^4 + g4 p^3 + g3 p^2 + g2 p + g1 must be Hurwitz, got {gamma}")
        if dt is not None:
            dt = float(dt)
            if not (math.isfinite(dt) and dt > 0):
                raise ValueError(f"dt: expected a positive sample time in s, got {dt!r}")
        self.path, self.vehicle, self.gamma, self.dt = path, vehicle, gamma, dt
        self.limit_forces = bool(limit_forces)
        self.search_samples = int(search_samples)
        self.yaw_reference = bool(getattr(path, "has_yaw_reference", False))
        self._normal_form = fast_function(
            "normal_form_yawref" if self.yaw_reference else "normal_form")
        self._params = (self.g, self.l)
        self._mixer = _ForceMixer(vehicle, self.g, self.l, self.limit_forces)
        self.reset()

    def reset(self) -> None:
        self.initialised = False
        self.s_prev = self.sigma_acc = self.t0 = self.s = 0.0
        self.ext = [0.0, 0.0, 0.0, 0.0]
        self.ext_sample = [0.0, 0.0, 0.0, 0.0]
        self.U = [0.0] * 4
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.status = STATUS_NOT_INITIALISED

    @property
    def sigma(self) -> float:
        """Arc length at the last sample (``sigma_acc``)."""
        return self.sigma_acc

    def gains_summary(self) -> dict:
        """``gamma`` (for ``SimulationResult.meta``)."""
        return {"gamma": list(self.gamma)}

    def start(self, t: float, P: Sequence[float]) -> float:
        """Global search of s at the first sample; sigma = 0, t0 = t. Returns s."""
        s = global_search(self.path, P, self.search_samples)
        if s is None:
            raise ValueError("state: the initial position has no regular closest point on the path")
        self.s_prev = self.s = s
        self.sigma_acc = 0.0
        self.t0 = float(t)
        self.initialised = True
        return s

    def deviations(self, t: float, x16: Sequence[float], s: float, sigma: float):
        """(xi~, q, b) at the extended state from the generated ``normal_form``: ``xi~`` a
        4x4 nested list, rows xi~1..xi~4 (eq. 19), columns (sigma, e1, e2, dphi); ``q`` (4,);
        ``b`` column-major flat (16,)."""
        jet = self.path.jet(s).ravel().tolist()
        x = list(x16)
        if self.yaw_reference:
            xi, q, b = self._normal_form(x, sigma, jet, self._params, self.path.yaw_jet(s).tolist())
        else:
            xi, q, b = self._normal_form(x, sigma, jet, self._params)
        rows = [xi[0:4], xi[4:8], xi[8:12], xi[12:16]]
        rows[0][0] -= self.speed * (t - self.t0)
        rows[0][3] = wrap_angle(rows[0][3])
        rows[1][0] -= self.speed
        return rows, q, b

    def control(self, t: float, x16: Sequence[float], s: float, sigma: float) -> list[float]:
        """Eq. 21: ``U = b^-1 (-q - g1 xi~1 - g2 xi~2 - g3 xi~3 - g4 xi~4)``."""
        xi, q, b = self.deviations(t, x16, s, sigma)
        g1, g2, g3, g4 = self.gamma
        w = [-q[j] - g1 * xi[0][j] - g2 * xi[1][j] - g3 * xi[2][j] - g4 * xi[3][j]
             for j in range(4)]
        U = lu_solve4(b, w)
        if U is None or not _finite(*U):
            raise ValueError(f"x16: b is singular or not finite at t = {t:g} s")
        return U

    def forces(self, x16: Sequence[float], U: Sequence[float]) -> tuple:
        """Statement 2 from the extension part of ``x16`` and ``u3 = v3``, ``u4 = v4``."""
        return self._mixer.from_extension(x16[12:16], U[2], U[3])

    def step(self, t: float, state: Sequence[float]) -> tuple[tuple, int]:
        """Sampled eq. 21 on the true plant state (12,); zero-order hold over ``dt``."""
        if self.dt is None:
            raise ValueError("dt: the sampled use needs the controller's sample time")
        P = state[0:3]
        if not self.initialised:
            self.start(t, P)
        s = newton(self.path, P, self.s_prev)
        if s is None:
            raise ValueError(f"state: projection failed at t = {t:g} s (outside the tube of the path)")
        self.sigma_acc += arc_increment(self.path, self.s_prev, s)
        self.s_prev = self.s = s
        x16 = list(state) + self.ext
        U = self.control(t, x16, s, self.sigma_acc)
        F = self.forces(x16, U)
        self.ext_sample = list(self.ext)
        _propagate_extension(self.ext, U[0], U[1], self.dt)
        self.U, self.F, self.status = U, F, STATUS_OK
        return F, STATUS_OK
