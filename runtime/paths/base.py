"""The Path contract: the curve eta(s) the quadcopter follows, given by its jet, and the one set
of argument validators the path modules share.

Contract (docs/architecture.md, "Path jet"):

- ``path.jet(s)`` -> ``np.ndarray`` of shape (6, 3), ``jet[k] = d^k eta / ds^k`` at ``s``, k = 0..5,
  exact derivatives with respect to the curve's own parameter ``s`` (not necessarily arc length).
  An array of parameters of shape S gives shape S + (6, 3).
- ``path.arc_length(s)`` -> sigma(s), the arc length from ``s_range[0]`` to ``s`` (signed, monotone).
  For a closed curve it is continuous on the *unwrapped* parameter: ``s`` beyond the period keeps
  counting laps, ``arc_length(s + period) = arc_length(s) + length``. For an open curve it
  extends past the ends along the curve's own continuation.
- ``path.s_range`` = (a, b); ``path.closed``; ``path.period`` (b - a when closed, else None);
  ``path.length`` = sigma(b).
- ``path.jet(s, rows)`` -> ``path.jet(s)[..., rows, :]`` for a slice ``rows`` of the derivative
  orders (e.g. ``slice(1, 3)``: eta', eta''), the same numbers, computed without the other rows
  where the path can (the built-in curves' array jets).
- ``path.jet2(s)`` -> ``[eta, eta', eta'']`` as nested lists of floats (scalar s only): the rows
  the closest-point Newton needs, without array overhead.
- ``path.position(s)``, ``path.speed(s)`` = |eta'(s)|, ``path.wrap(s)`` (closed: into the range).
- ``path.yaw_jet(s)`` -> ``(5,)`` with ``yaw_jet[k] = d^k phi_ref / ds^k`` (Remark 2), or ``None``
  when the path carries no designer yaw reference (the default). ``with_yaw_reference(path, f)``
  attaches one.
- A closed path accepts any real ``s`` (it is periodic); an open path accepts any real ``s`` too
  and evaluates its natural continuation (lines and analytic curves continue, splines extrapolate
  their end pieces), so Newton steps may leave the range; ``quadpath.paths.projection`` flags that.

Vertical tangents (Remark 2): the tangent-frame deviations use alpha = atan2(t_y, t_x), undefined
where the tangent is vertical. ``max_tangent_elevation(path)`` gives the largest climb angle
|beta| over the path, and ``check_vertical_tangent(path, min_angle_from_vertical_deg)`` raises
ValueError for a path that comes within that angle of vertical unless it has a yaw reference;
``min_angle_from_vertical(path)`` gives that angle in degrees.
Constructors do not call it (a yaw reference may be attached afterwards); the scenario loader does.

Performance: ``jet`` for a Python float is pure-``math`` code and one small array construction
(a few microseconds); it is called in every controller step and Newton iteration.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "ALL_ROWS", "JET_ORDER", "Path", "YawReferencedPath", "as_number", "as_point", "as_s_range",
    "check_vertical_tangent", "dot3", "max_tangent_elevation", "min_angle_from_vertical", "stack_rows",
    "with_yaw_reference",
]

JET_ORDER = 5  # jet rows 0..5
ALL_ROWS = slice(0, JET_ORDER + 1)
_POSITION, _FIRST = slice(0, 1), slice(1, 2)  # the rows eta, eta'
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)


# ------------------------------------------------------------------ validators
def as_number(value: Any, name: str, positive: bool = False) -> float:
    """``value`` as a finite float (> 0 with ``positive``), else ValueError naming ``name``."""
    expected = "a positive finite number" if positive else "a finite number"
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {expected}, got {value!r}") from exc
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise ValueError(f"{name}: expected {expected}, got {value!r}")
    return v


def as_point(value: Any, name: str) -> np.ndarray:
    """``value`` as 3 finite numbers (array (3,)), else ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}") from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return arr


def as_s_range(value: Any, name: str = "s_range") -> tuple[float, float]:
    """``value`` as ``(a, b)`` with finite a < b, else ValueError naming ``name``."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected [a, b] with finite a < b, got {value!r}") from exc
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ValueError(f"{name}: expected [a, b] with finite a < b, got {value!r}")
    return a, b


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of arrays (..., 3), summed as ``(a0 b0 + a1 b1) + a2 b2`` (the order of
    ``np.sum(a * b, axis=-1)`` over a contiguous last axis, without its reduction overhead)."""
    return (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]) + a[..., 2] * b[..., 2]


def stack_rows(rows: Sequence[Sequence[Any]], s: np.ndarray) -> np.ndarray:
    """Rows of (possibly constant) components -> array of shape s.shape + (len(rows), 3)."""
    out = np.empty(s.shape + (len(rows), 3))
    for k, row in enumerate(rows):
        for d, value in enumerate(row):
            out[..., k, d] = value
    return out


class Path(ABC):
    """A smooth regular curve eta: R -> R^3 with its jet, arc length and range.

    Subclasses implement ``_jet_scalar(s: float) -> (6, 3)`` and, for speed,
    ``_jet_array(s: ndarray) -> s.shape + (6, 3)`` (the default loops): deliberate twins, the
    scalar one for the controller step, the array one for grids and truth columns (tests check
    they agree), and optionally ``_jet_rows(s: ndarray, rows: slice)``, the array jet's rows
    ``rows`` alone (the default slices ``_jet_array``). They may override
    ``_arc_breakpoints()`` (panel boundaries for the arc-length table, e.g. spline knots) or
    ``arc_length`` itself when it has a closed form.
    """

    def __init__(self, s_range: tuple[float, float], closed: bool) -> None:
        self.s_range: tuple[float, float] = as_s_range(s_range)
        self.closed: bool = bool(closed)
        self.period: float | None = (self.s_range[1] - self.s_range[0]) if self.closed else None
        self._arc_table: tuple[np.ndarray, np.ndarray] | None = None

    # ----------------------------------------------------------------- jet
    @abstractmethod
    def _jet_scalar(self, s: float) -> np.ndarray:
        """(6, 3) jet at a finite float s."""

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        flat = s.reshape(-1)
        out = np.empty((flat.size, JET_ORDER + 1, 3))
        for i, si in enumerate(flat.tolist()):
            out[i] = self._jet_scalar(si)
        return out.reshape(s.shape + (JET_ORDER + 1, 3))

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        return self._jet_array(s)[..., rows, :]

    def jet(self, s: float | np.ndarray, rows: slice | None = None) -> np.ndarray:
        """Jet (6, 3): ``jet[k] = d^k eta/ds^k (s)``, k = 0..5; array s -> s.shape + (6, 3).
        ``rows``: a slice of the derivative orders, ``jet(s)[..., rows, :]`` (for an array s
        computed without the other rows where the path can)."""
        if rows is not None and not isinstance(rows, slice):
            raise ValueError(f"rows: expected a slice of the jet rows 0..{JET_ORDER}, got {rows!r}")
        if isinstance(s, float):  # fast path (controller step, Newton); np.float64 too
            if s - s != 0.0:  # NaN or inf
                raise ValueError(f"s: expected a finite parameter, got {s!r}")
            return self._jet_scalar(s) if rows is None else self._jet_scalar(s)[rows]
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        if arr.ndim == 0:
            return self.jet(float(arr), rows)
        return self._jet_array(arr) if rows is None else self._jet_rows(arr, rows)

    def jet_flat(self, s: float) -> list[float]:
        """The jet (6, 3) at a float s flattened row-major as 18 Python floats (``jet[3 k + i]``, the
        controller step's form), without array overhead where the path has a scalar formula."""
        if s - s != 0.0:  # NaN or inf
            raise ValueError(f"s: expected a finite parameter, got {s!r}")
        return self._jet_flat(s)

    def _jet_flat(self, s: float) -> list[float]:
        return self._jet_scalar(s).ravel().tolist()

    def jet2(self, s: float) -> list[list[float]]:
        """[eta, eta', eta''] at a finite float s as nested lists of floats: the part of the jet
        the closest-point Newton needs, without array overhead (:mod:`quadpath.paths.projection`)."""
        return self._jet_scalar(s)[:3].tolist()

    def position(self, s: float | np.ndarray) -> np.ndarray:
        """eta(s): (3,) or s.shape + (3,)."""
        return self.jet(s, _POSITION)[..., 0, :]

    def speed(self, s: float | np.ndarray) -> float | np.ndarray:
        """|eta'(s)| (m per unit of s)."""
        d1 = self.jet(s, _FIRST)[..., 0, :]
        out = np.sqrt(dot3(d1, d1))
        return float(out) if out.ndim == 0 else out

    def yaw_jet(self, s: float) -> np.ndarray | None:
        """Designer yaw reference jet (5,), ``yaw_jet[k] = d^k phi_ref/ds^k`` (Remark 2), or None."""
        return None

    @property
    def has_yaw_reference(self) -> bool:
        return False

    def wrap(self, s: float) -> float:
        """For a closed path, s reduced into [s_range[0], s_range[0] + period); else s unchanged."""
        if not self.closed:
            return s
        a = self.s_range[0]
        return a + (s - a) % self.period

    # --------------------------------------------------------- arc length
    def _arc_breakpoints(self) -> np.ndarray:
        """Panel boundaries over s_range for the arc-length table (smooth integrand inside)."""
        a, b = self.s_range
        return np.linspace(a, b, 257)

    def _build_arc_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Cumulative arc length at panel boundaries: 12-point Gauss-Legendre per panel, panels
        halved (up to 8 times) until one panel and its two halves agree to 1e-14 relative."""
        brk = np.asarray(self._arc_breakpoints(), dtype=float)
        for _ in range(8):
            lo, hi = brk[:-1], brk[1:]
            mid = 0.5 * (lo + hi)
            whole = self._gauss_integral(lo, hi)
            halves = self._gauss_integral(lo, mid) + self._gauss_integral(mid, hi)
            bad = np.abs(whole - halves) > 1e-14 * (1.0 + np.abs(halves))
            if not np.any(bad):
                break
            brk = np.sort(np.concatenate((brk, mid[bad])))
        panel = self._gauss_integral(brk[:-1], brk[1:])
        cum = np.concatenate(([0.0], np.cumsum(panel)))
        return brk, cum

    def _gauss_integral(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Integral of |eta'| from a to b (elementwise) by one 12-point Gauss-Legendre panel."""
        half = 0.5 * (b - a)
        nodes = (0.5 * (a + b))[..., None] + half[..., None] * _GL_NODES
        return half * (self.speed(nodes) @ _GL_WEIGHTS)

    def _arc_in_range(self, s: np.ndarray) -> np.ndarray:
        """sigma(s) for s in [a, b] from the table plus one local Gauss panel."""
        if self._arc_table is None:
            self._arc_table = self._build_arc_table()
        brk, cum = self._arc_table
        idx = np.clip(np.searchsorted(brk, s, side="right") - 1, 0, brk.size - 2)
        return cum[idx] + self._gauss_integral(brk[idx], s)

    def _arc_outside(self, start: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Integral of |eta'| from start to s (open path continuation), panels of table width."""
        brk, _ = self._arc_table
        width = float(np.max(np.diff(brk)))
        n = int(np.max(np.ceil(np.abs(s - start) / width))) if s.size else 1
        n = max(n, 1)
        total = np.zeros_like(s)
        step = (s - start) / n
        for i in range(n):
            total += self._gauss_integral(start + i * step, start + (i + 1) * step)
        return total

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        """sigma(s) = integral from s_range[0] to s of |eta'(u)| du (unwrapped for closed paths)."""
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        flat = np.atleast_1d(arr).reshape(-1)
        a, b = self.s_range
        if self._arc_table is None:
            self._arc_table = self._build_arc_table()
        if self.closed:
            laps = np.floor((flat - a) / self.period)
            local = np.clip(flat - laps * self.period, a, b)
            out = laps * self.length + self._arc_in_range(local)
        else:
            out = self._arc_in_range(np.clip(flat, a, b))
            above, below = flat > b, flat < a
            if np.any(above):
                out[above] = self.length + self._arc_outside(np.full(above.sum(), b), flat[above])
            if np.any(below):
                out[below] = self._arc_outside(np.full(below.sum(), a), flat[below])
        return float(out[0]) if arr.ndim == 0 else out.reshape(arr.shape)

    @property
    def length(self) -> float:
        """sigma(s_range[1]): the length of one lap (closed) or of the whole range (open)."""
        if self._arc_table is None:
            self._arc_table = self._build_arc_table()
        return float(self._arc_table[1][-1])

    # ---------------------------------------------------------- checks
    def _check_regular(self, n: int = 2001, name: str = "path") -> None:
        """ValueError unless the curve is finite and regular (|eta'| > 0) at n samples."""
        a, b = self.s_range
        jets = self.jet(np.linspace(a, b, n))
        if not np.all(np.isfinite(jets)):
            bad = np.argwhere(~np.isfinite(jets).all(axis=(1, 2)))[0, 0]
            raise ValueError(f"{name}: not finite at s = {np.linspace(a, b, n)[bad]:.6g}")
        if float(np.max(np.abs(jets))) > 1e100:
            raise ValueError(f"{name}: the curve or its derivatives exceed 1e100 on s_range")
        sp = np.sqrt(np.sum(jets[:, 1, :] ** 2, axis=-1))
        scale = max(float(np.max(sp)), 1e-300)
        if np.min(sp) <= 1e-9 * scale:
            bad = int(np.argmin(sp))
            raise ValueError(
                f"{name}: not regular (|eta'(s)| = 0) near s = {np.linspace(a, b, n)[bad]:.6g}"
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(s_range={self.s_range}, closed={self.closed})"


# ---------------------------------------------------------------- built-ins
class YawReferencedPath(Path):
    """``path`` with a designer yaw reference phi_ref(s) (Remark 2).

    ``yaw`` is a callable ``yaw(s: float) -> sequence of 5`` giving d^k phi_ref/ds^k, k = 0..4
    (e.g. ``quadpath.paths.expression.ExpressionYaw``). Everything else delegates to ``path``.
    """

    def __init__(self, path: Path, yaw: Callable[[float], Any]) -> None:
        if not isinstance(path, Path):
            raise ValueError(f"path: expected a quadpath Path, got {type(path).__name__}")
        if not callable(yaw):
            raise ValueError("yaw: expected a callable s -> (5,) yaw jet")
        probe = np.asarray(yaw(float(path.s_range[0])), dtype=float)
        if probe.shape != (5,) or not np.all(np.isfinite(probe)):
            raise ValueError("yaw: must return 5 finite numbers (d^k phi_ref/ds^k, k = 0..4)")
        self.base = path
        self._yaw = yaw
        self.s_range, self.closed, self.period = path.s_range, path.closed, path.period
        self._arc_table = None

    def _jet_scalar(self, s: float) -> np.ndarray:
        return self.base._jet_scalar(s)

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self.base._jet_array(s)

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        return self.base._jet_rows(s, rows)

    def _jet_flat(self, s: float) -> list[float]:
        return self.base._jet_flat(s)

    def jet2(self, s: float) -> list[list[float]]:
        return self.base.jet2(s)

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        return self.base.arc_length(s)

    @property
    def length(self) -> float:
        return self.base.length

    def yaw_jet(self, s: float) -> np.ndarray:
        return np.asarray(self._yaw(float(s)), dtype=float)

    @property
    def has_yaw_reference(self) -> bool:
        return True

    def __getattr__(self, name: str) -> Any:  # expose the base path's own attributes
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)


def with_yaw_reference(path: Path, yaw: Callable[[float], Any]) -> YawReferencedPath:
    """Attach a designer yaw reference (Remark 2) to ``path``."""
    return YawReferencedPath(path, yaw)


# ------------------------------------------------------- vertical tangents
def _elevation(path: Path, s: np.ndarray | float) -> np.ndarray:
    d1 = path.jet(s)[..., 1, :]
    return np.arctan2(np.abs(d1[..., 2]), np.hypot(d1[..., 0], d1[..., 1]))


def max_tangent_elevation(path: Path, samples: int = 4001) -> tuple[float, float]:
    """Largest climb angle |beta(s)| = atan2(|t_z|, |t_xy|) over s_range (rad) and where.

    Dense sampling, then a bounded refinement around the best sample. The tangent comes within
    ``pi/2 - angle`` of vertical.
    """
    from scipy.optimize import minimize_scalar

    if int(samples) < 3:
        raise ValueError(f"samples: expected an integer >= 3, got {samples!r}")
    a, b = path.s_range
    grid = np.linspace(a, b, int(samples))
    elev = _elevation(path, grid)
    i = int(np.argmax(elev))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda u: -float(_elevation(path, float(u))), bounds=(lo, hi), method="bounded",
        options={"xatol": 1e-12 * (1.0 + abs(hi))},
    )
    if res.success and -res.fun > elev[i]:
        return float(-res.fun), float(res.x)
    return float(elev[i]), float(grid[i])


def min_angle_from_vertical(path: Path, samples: int = 4001) -> float:
    """Smallest angle between the tangent and the vertical over s_range, in degrees
    (90 - max climb angle; 0 means the tangent is vertical somewhere)."""
    return 90.0 - math.degrees(max_tangent_elevation(path, samples)[0])


def check_vertical_tangent(path: Path, min_angle_from_vertical_deg: float = 5.0) -> None:
    """Refuse (ValueError) a path whose tangent comes within the given angle of vertical,
    unless it carries a designer yaw reference (Remark 2: alpha = atan2(t_y, t_x) is undefined
    at a vertical tangent)."""
    limit = as_number(min_angle_from_vertical_deg, "min_angle_from_vertical_deg")
    if not 0.0 <= limit < 90.0:
        raise ValueError(
            f"min_angle_from_vertical_deg: expected a value in [0, 90), got {limit!r}"
        )
    if path.has_yaw_reference:
        return
    elev, s_at = max_tangent_elevation(path)
    closest = 90.0 - math.degrees(elev)
    if closest <= limit:
        raise ValueError(
            f"path: the tangent comes within {closest:.3g} deg of vertical at s = {s_at:.6g} "
            f"(limit {limit:g} deg); the tangent heading alpha is undefined there (Remark 2): "
            "give a yaw reference (path.yaw) or change the path"
        )
