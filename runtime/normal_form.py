"""Python API of the exact normal form (Statement 1, eq. 12), backed by the generated functions.

The functions are the CasADi Functions that `make derive` serialized into generated/functions/
(the same expression graphs as the generated C); nothing is derived at import or call time.

    r = quadpath.normal_form(x, s, sigma, jet, g=9.81, l=0.5)
    r.xi (4, 4): xi[k] = xi_{k+1}, columns (sigma, e1, e2, dphi);  r.q (4,);  r.b, r.b0, r.btilde (4, 4)

with xi4' = q + b U (eq. 12), U = (v1, v2, v3, v4), b0 = b at the nominal state (on the path, level,
hover thrust, same yaw and path point; docs/architecture.md) and btilde = b - b0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources

import casadi as ca
import numpy as np

STATE_SIZE = 16
JET_SHAPE = (6, 3)
YAW_JET_SIZE = 5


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


def _array(value: object, name: str, shape: tuple[int, ...]) -> np.ndarray:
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
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected finite values, got NaN or Inf")
    return array


def _scalar(value: object, name: str) -> float:
    return float(_array(value, name, ()))


def _check_parameters(g: object, l: object) -> tuple[float, float]:
    g_value, l_value = _scalar(g, "g"), _scalar(l, "l")
    if g_value <= 0:
        raise ValueError(f"g: expected a positive gravity, got {g_value}")
    if not 0 < l_value < 1:
        raise ValueError(f"l: expected the saturation level in the open interval (0, 1), got {l_value}")
    return g_value, l_value


def _check_frame(jet: np.ndarray, yaw_jet: np.ndarray | None) -> None:
    """The deviation frame needs a regular curve and a defined heading: the tangent heading (eq. 7,
    undefined at a vertical tangent) or Remark 2's yaw reference, whose lateral axis
    h = (-sin phi_ref, cos phi_ref, 0) must not be parallel to the tangent (docs/paper-notes.md)."""
    tangent = jet[..., 1, :]
    speed = np.sqrt(np.sum(tangent * tangent, axis=-1))
    if np.any(~(speed > 0)):
        raise ValueError("jet: eta'(s) = 0 (jet[1] is zero), the curve is not regular at s")
    if yaw_jet is None:
        if np.any(np.hypot(tangent[..., 0], tangent[..., 1]) <= 1e-9 * speed):
            raise ValueError("jet: the tangent is vertical, the heading is undefined: pass yaw_jet (Remark 2)")
        return
    phi = yaw_jet[..., 0]
    along = (-np.sin(phi) * tangent[..., 0] + np.cos(phi) * tangent[..., 1]) / speed
    if np.any(np.sqrt(np.maximum(0.0, 1.0 - along * along)) <= 1e-6):
        raise ValueError("yaw_jet: the yaw reference's lateral axis (-sin phi_ref, cos phi_ref, 0) is parallel "
                         "to the tangent: the frame of Remark 2 is undefined here")


def _check_geometry(position: np.ndarray, jet: np.ndarray, yaw_jet: np.ndarray | None, name: str) -> None:
    """The closest-point model needs a regular curve, a point inside the tube and a defined yaw reference."""
    _check_frame(jet, yaw_jet)
    tangent = jet[..., 1, :]
    speed_sq = np.sum(tangent * tangent, axis=-1)
    tube = speed_sq - np.sum((position - jet[..., 0, :]) * jet[..., 2, :], axis=-1)
    if np.any(tube <= 1e-12 * speed_sq):
        raise ValueError(f"{name}: the position is outside the tube of the path (1 - kappa e <= 0): "
                         "s is not a regular closest point")


def _result(xi: np.ndarray, q: np.ndarray, b: np.ndarray, b0: np.ndarray) -> NormalFormResult:
    if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(q)) and np.all(np.isfinite(b))):
        raise ValueError("x: the normal form is not finite at this state (b is singular here, see README)")
    return NormalFormResult(xi=xi, q=q, b=b, b0=b0, btilde=b - b0)


def normal_form(x: object, s: object, sigma: object, jet: object, g: float = 9.81, l: float = 0.5,
                yaw_jet: object | None = None) -> NormalFormResult:
    """Exact normal form at one state (eq. 12; Delta = 0, docs/paper-notes.md "Deviation coordinates").

    x: (16,) extended state; s: closest-point parameter (the jet is taken there; s itself does not enter);
    sigma: arc length at s; jet: (6, 3), jet[k] = d^k eta/ds^k; yaw_jet: optional (5,) designer yaw
    reference jet (Remark 2). Raises ValueError naming the argument on bad input.
    """
    x_arr = _array(x, "x", (STATE_SIZE,))
    _scalar(s, "s")
    sigma_value = _scalar(sigma, "sigma")
    jet_arr = _array(jet, "jet", JET_SHAPE)
    params = _check_parameters(g, l)
    yaw_arr = None if yaw_jet is None else _array(yaw_jet, "yaw_jet", (YAW_JET_SIZE,))
    _check_geometry(x_arr[0:3], jet_arr, yaw_arr, "x")
    suffix, extra = ("", []) if yaw_arr is None else ("_yawref", [yaw_arr])
    xi, q, b = generated_function("normal_form" + suffix)(x_arr, sigma_value, jet_arr.reshape(-1), params, *extra)
    b0 = generated_function("nominal_b" + suffix)(x_arr[6], jet_arr.reshape(-1), params, *extra)
    return _result(np.array(xi).reshape(4, 4), np.array(q).reshape(4), np.array(b), np.array(b0))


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
    _check_geometry(x_arr[:, 0:3], jet_arr, yaw_arr, "x")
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
    _check_frame(jet_arr, yaw_arr)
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
    _check_frame(jet_arr, yaw_arr)
    if yaw_arr is not None:
        args.append(yaw_arr)
    return np.array(generated_function("nominal_b" + suffix)(*args))
