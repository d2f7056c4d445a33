"""Python API of the exact normal form (Statement 1, eq. 12), backed by the generated functions.

The functions are the CasADi Functions that `make derive` serialized into generated/functions/
(the same expression graphs as the generated C); nothing is derived at import or call time.

    r = quadpath.normal_form(x, s, sigma, jet, g=9.81, l=0.5)
    r.xi (4, 4): xi[k] = xi_{k+1}, columns (sigma, e1, e2, dphi);  r.q (4,);  r.b, r.b0, r.btilde (4, 4)

with xi4' = q + b U (eq. 12), U = (v1, v2, v3, v4), b0 = b at the nominal state (on the path, level,
hover thrust, same yaw and path point; docs/architecture.md) and btilde = b - b0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

import casadi as ca
import numpy as np
from quadpath import model_c

STATE_SIZE = 16
JET_SHAPE = (6, 3)
YAW_JET_SIZE = 5
_FLOAT64 = np.dtype(np.float64)  # native float64 arrays (others take the converting path)
# the packed output of quadpath.model_c as rows of 4: xi (4 rows), q, the columns of b, the columns of b0
_XI_ROWS, _Q_ROW = slice(model_c.XI // 4, model_c.Q // 4), model_c.Q // 4
_B_ROWS, _B0_ROWS = slice(model_c.B // 4, model_c.B0 // 4), slice(model_c.B0 // 4, model_c.N_OUT // 4)


@dataclass(frozen=True)
class NormalFormResult:
    """xi (4, 4), q (4,), b, b0, btilde (4, 4); with a leading batch axis from normal_form_batch."""

    xi: np.ndarray
    q: np.ndarray
    b: np.ndarray
    b0: np.ndarray
    btilde: np.ndarray


@cache
def generated_function(name: str) -> ca.Function:
    """A generated CasADi Function by manifest name (e.g. "normal_form", "nominal_b_yawref"); no validation."""
    path = resources.files("quadpath.generated") / "functions" / f"{name}.casadi"
    if not path.is_file():
        raise ValueError(f"name: no generated function {name!r} (run `make derive`)")
    return ca.Function.load(str(path))


def _array(value: object, name: str, shape: tuple[int, ...], finite: bool = True) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype is _FLOAT64:  # the common case: real already, no copy
        if value.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {value.shape}")
        if finite and not np.isfinite(value).all():
            raise ValueError(f"{name}: expected finite values, got NaN or Inf")
        return value
    try:
        raw = np.asarray(value)
        if np.iscomplexobj(raw) or (raw.dtype == object and any(isinstance(v, complex) for v in raw.flat)):
            raise ValueError(f"{name}: expected real numbers, got complex values")
        array = raw.astype(float)
    except (TypeError, ValueError) as exc:
        if "complex" in str(exc):
            raise ValueError(f"{name}: expected real numbers, got complex values") from None
        raise ValueError(f"{name}: expected a numeric array of shape {shape}") from None
    if array.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}")
    if finite and not np.isfinite(array).all():
        raise ValueError(f"{name}: expected finite values, got NaN or Inf")
    return array


_PLAIN_REALS = (float, int, np.float64)


def _scalar(value: object, name: str) -> float:
    if type(value) in _PLAIN_REALS:  # the common cases (numpy's float64 is a float), without numpy
        if math.isfinite(value):
            return float(value)
        raise ValueError(f"{name}: expected finite values, got NaN or Inf")
    return float(_array(value, name, ()))


def _check_parameters(g: object, l: object) -> tuple[float, float]:
    g_value, l_value = _scalar(g, "g"), _scalar(l, "l")
    if g_value <= 0:
        raise ValueError(f"g: expected a positive gravity, got {g_value}")
    if not 0 < l_value < 1:
        raise ValueError(f"l: expected the saturation level in the open interval (0, 1), got {l_value}")
    return g_value, l_value


def _check_frame(jet: list[float], yaw0: float | None) -> float:
    """The deviation frame needs a regular curve and a defined heading: the tangent heading (eq. 7,
    undefined at a vertical tangent) or Remark 2's yaw reference ``yaw0 = phi_ref(s)``, whose lateral axis
    h = (-sin phi_ref, cos phi_ref, 0) must not be parallel to the tangent (docs/paper-notes.md).
    ``jet`` is the flattened (6, 3) jet as Python floats (cheap: no numpy on the single-call path).
    Returns ``|eta'|^2``."""
    t0, t1, t2 = jet[3:6]
    speed_sq = t0 * t0 + t1 * t1 + t2 * t2
    if not speed_sq > 0:
        raise ValueError("jet: eta'(s) = 0 (jet[1] is zero), the curve is not regular at s")
    if yaw0 is None:
        if math.hypot(t0, t1) <= 1e-9 * math.sqrt(speed_sq):
            raise ValueError("jet: the tangent is vertical, the heading is undefined: pass yaw_jet (Remark 2)")
        return speed_sq
    along = (-math.sin(yaw0) * t0 + math.cos(yaw0) * t1) / math.sqrt(speed_sq)
    if math.sqrt(max(0.0, 1.0 - along * along)) <= 1e-6:
        raise ValueError("yaw_jet: the yaw reference's lateral axis (-sin phi_ref, cos phi_ref, 0) is parallel "
                         "to the tangent: the frame of Remark 2 is undefined here")
    return speed_sq


def _check_geometry(position: list[float], jet: list[float], yaw0: float | None, name: str) -> None:
    """The closest-point model needs a regular curve, a point inside the tube and a defined yaw
    reference; ``position`` (3) and ``jet`` (18, flattened (6, 3)) as Python floats."""
    speed_sq = _check_frame(jet, yaw0)
    px, py, pz = position
    e0, e1, e2, _, _, _, k0, k1, k2 = jet[0:9]
    tube = speed_sq - ((px - e0) * k0 + (py - e1) * k1 + (pz - e2) * k2)
    if tube <= 1e-12 * speed_sq:
        raise ValueError(f"{name}: the position is outside the tube of the path (1 - kappa e <= 0): "
                         "s is not a regular closest point")


def _result(xi: np.ndarray, q: np.ndarray, b: np.ndarray, b0: np.ndarray) -> NormalFormResult:
    if not (np.isfinite(xi).all() and np.isfinite(q).all() and np.isfinite(b).all()):
        raise ValueError("x: the normal form is not finite at this state (b is singular here, see README)")
    return NormalFormResult(xi=xi, q=q, b=b, b0=b0, btilde=b - b0)


def normal_form(x: object, s: object, sigma: object, jet: object, g: float = 9.81, l: float = 0.5,
                yaw_jet: object | None = None) -> NormalFormResult:
    """Exact normal form at one state (eq. 12; Delta = 0, docs/paper-notes.md "Deviation coordinates").

    x: (16,) extended state; s: closest-point parameter (the jet is taken there; s itself does not enter);
    sigma: arc length at s; jet: (6, 3), jet[k] = d^k eta/ds^k; yaw_jet: optional (5,) designer yaw
    reference jet (Remark 2). Raises ValueError naming the argument on bad input.

    Evaluated by the generated host C (:mod:`quadpath.model_c`, compiled on first use); the same
    graphs as :func:`generated_function`.
    """
    x_arr = _array(x, "x", (STATE_SIZE,), finite=False)
    _scalar(s, "s")
    sigma_value = _scalar(sigma, "sigma")
    jet_arr = _array(jet, "jet", JET_SHAPE, finite=False)
    params = _check_parameters(g, l)
    yaw_arr = None if yaw_jet is None else _array(yaw_jet, "yaw_jet", (YAW_JET_SIZE,), finite=False)
    model = model_c.normal_form_c(yaw_arr is not None)
    with model.lock:
        inputs = model.inputs
        inputs[model_c.X:model_c.SIGMA] = x_arr
        inputs[model_c.SIGMA] = sigma_value
        inputs[model_c.JET:model_c.PARAMS] = jet_arr.reshape(-1)
        inputs[model_c.PARAMS:model_c.YAW_JET] = params
        if yaw_arr is not None:
            inputs[model_c.YAW_JET:] = yaw_arr
        packed = inputs.tolist()
        if not math.isfinite(sum(packed)):  # one cheap check for all (NaN/Inf propagate); then name the argument
            for value, name in ((x_arr, "x"), (jet_arr, "jet"), (yaw_arr, "yaw_jet")):
                if value is not None:
                    _array(value, name, value.shape)
        _check_geometry(packed[0:3], packed[model_c.JET:model_c.PARAMS],
                        None if yaw_arr is None else packed[model_c.YAW_JET], "x")
        out = model.evaluate()
    if not math.isfinite(sum(out.tolist()[: model_c.B0])) and not np.isfinite(out[: model_c.B0]).all():
        raise ValueError("x: the normal form is not finite at this state (b is singular here, see README)")
    rows = out.reshape(-1, 4)
    b, b0 = rows[_B_ROWS].T, rows[_B0_ROWS].T
    result = object.__new__(NormalFormResult)  # the frozen dataclass's fields, without its per-field setattr
    result.__dict__.update(xi=rows[_XI_ROWS], q=rows[_Q_ROW], b=b, b0=b0, btilde=b - b0)
    return result


def normal_form_batch(x: object, s: object, sigma: object, jet: object, g: float = 9.81, l: float = 0.5,
                      yaw_jet: object | None = None) -> NormalFormResult:
    """normal_form for N states at once: x (N, 16), s (N,), sigma (N,), jet (N, 6, 3), yaw_jet (N, 5)."""
    x_arr = np.asarray(x)
    if x_arr.ndim != 2:
        raise ValueError(f"x: expected shape (N, 16), got {x_arr.shape}")
    n = x_arr.shape[0]
    if n == 0:
        raise ValueError("x: expected at least one state, got an empty batch (shape (0, 16))")
    x_arr = _array(x, "x", (n, STATE_SIZE))
    _array(s, "s", (n,))
    sigma_arr = _array(sigma, "sigma", (n,))
    jet_arr = _array(jet, "jet", (n, *JET_SHAPE))
    params = np.tile(np.array(_check_parameters(g, l))[:, None], (1, n))
    yaw_arr = None if yaw_jet is None else _array(yaw_jet, "yaw_jet", (n, YAW_JET_SIZE))
    yaw0s = [None] * n if yaw_arr is None else yaw_arr[:, 0].tolist()
    for x_row, jet_row, yaw0 in zip(x_arr[:, 0:3].tolist(), jet_arr.reshape(n, 18).tolist(), yaw0s, strict=True):
        _check_geometry(x_row, jet_row, yaw0, "x")
    suffix, extra = ("", []) if yaw_arr is None else ("_yawref", [yaw_arr.T])
    jets = jet_arr.reshape(n, 18).T
    xi, q, b = generated_function("normal_form" + suffix).map(n)(x_arr.T, sigma_arr[None, :], jets, params, *extra)
    b0 = generated_function("nominal_b" + suffix).map(n)(x_arr[:, 6][None, :], jets, params, *extra)
    xi = np.array(xi).T.reshape(n, 4, 4)
    q = np.array(q).T
    b = np.array(b).reshape(4, n, 4).transpose(1, 0, 2)
    b0 = np.array(b0).reshape(4, n, 4).transpose(1, 0, 2)
    return _result(xi, q, b, b0)


def deviations(position: object, yaw: object, sigma: object, jet: object, yaw_jet: object | None = None) -> np.ndarray:
    """xi1 = (sigma, e1, e2, dphi) (eq. 6 with the frame of eq. 7); dphi is not wrapped. ValueError
    naming the argument when the frame is undefined (zero or vertical tangent without yaw_jet, a
    degenerate yaw reference)."""
    jet_arr = _array(jet, "jet", JET_SHAPE)
    args = [_array(position, "position", (3,)), _scalar(yaw, "yaw"), _scalar(sigma, "sigma"), jet_arr.reshape(-1)]
    suffix = "" if yaw_jet is None else "_yawref"
    yaw_arr = None if yaw_jet is None else _array(yaw_jet, "yaw_jet", (YAW_JET_SIZE,))
    _check_frame(jet_arr.reshape(-1).tolist(), None if yaw_arr is None else float(yaw_arr[0]))
    if yaw_arr is not None:
        args.append(yaw_arr)
    return np.array(generated_function("deviations" + suffix)(*args)).reshape(4)


def nominal_b(yaw: object, jet: object, g: float = 9.81, l: float = 0.5, yaw_jet: object | None = None) -> np.ndarray:
    """b0 = b(0, phi) of the observer-based law (eq. after 21): b at the nominal state with yaw phi.
    ValueError naming the argument when the frame is undefined (as for :func:`deviations`)."""
    jet_arr = _array(jet, "jet", JET_SHAPE)
    args = [_scalar(yaw, "yaw"), jet_arr.reshape(-1), _check_parameters(g, l)]
    suffix = "" if yaw_jet is None else "_yawref"
    yaw_arr = None if yaw_jet is None else _array(yaw_jet, "yaw_jet", (YAW_JET_SIZE,))
    _check_frame(jet_arr.reshape(-1).tolist(), None if yaw_arr is None else float(yaw_arr[0]))
    if yaw_arr is not None:
        args.append(yaw_arr)
    return np.array(generated_function("nominal_b" + suffix)(*args))
