"""Built-in analytic curves with exact jets (the Path contract of :mod:`quadpath.paths.base`):
``Line``, ``Circle``, ``Helix``, ``FigureEight`` (3D, non-self-crossing), ``Viviani``.
Elsewhere: ``quadpath.paths.spline.SplinePath``, ``quadpath.paths.expression.ExpressionPath``,
``quadpath.paths.surface.SurfacePath``.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
from quadpath.paths.base import ALL_ROWS, Path, as_number, as_point, stack_rows

__all__ = ["Circle", "FigureEight", "Helix", "Line", "Viviani"]


class Line(Path):
    """Straight segment eta(s) = start + s (end - start)/|end - start|, s in [0, |end - start|].

    Arc-length parameterized; an open path that continues beyond both ends.
    """

    def __init__(self, start: Sequence[float], end: Sequence[float]) -> None:
        p0 = as_point(start, "start")
        p1 = as_point(end, "end")
        length = float(np.linalg.norm(p1 - p0))
        if not length > 0.0:
            raise ValueError("end: must differ from start")
        super().__init__((0.0, length), closed=False)
        self.start, self.end = p0, p1
        self.direction = (p1 - p0) / length
        self._p = p0.tolist()
        self._d = self.direction.tolist()

    def _jet_scalar(self, s: float) -> np.ndarray:
        p, d = self._p, self._d
        z = (0.0, 0.0, 0.0)
        return np.array(((p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]), d, z, z, z, z))

    def jet2(self, s: float) -> list[list[float]]:
        p, d = self._p, self._d
        return [[p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]], d, [0.0, 0.0, 0.0]]

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, ALL_ROWS)

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        p, d = self._p, self._d
        jet = [[p[i] + s * d[i] for i in range(3)], d, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0)]
        return stack_rows(jet[rows], s)

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        return float(arr) if arr.ndim == 0 else arr.copy()


def _orthonormal_pair(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) with u, v, n right-handed orthonormal; (x, y) axes for n = z."""
    n = normal / np.linalg.norm(normal)
    if abs(n[2]) > 1.0 - 1e-12:
        u = np.array([1.0, 0.0, 0.0])
        v = np.cross(n, u)
        return u, v / np.linalg.norm(v)
    u = np.cross([0.0, 0.0, 1.0], n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


class Circle(Path):
    """Circle eta(s) = center + R (cos s u + sin s v), s in [0, 2 pi), closed.

    ``normal`` (default +z) fixes the plane and the direction of travel (counter-clockwise seen
    from the tip of ``normal``); for normal = z, u = x and v = y. A vertical circle (horizontal
    normal) has vertical tangents and needs a yaw reference (Remark 2).
    """

    def __init__(
        self,
        radius: float,
        center: Sequence[float] = (0.0, 0.0, 0.0),
        normal: Sequence[float] = (0.0, 0.0, 1.0),
    ) -> None:
        super().__init__((0.0, 2.0 * math.pi), closed=True)
        self.radius = as_number(radius, "radius", positive=True)
        self.center = as_point(center, "center")
        n = as_point(normal, "normal")
        if not np.linalg.norm(n) > 0.0:
            raise ValueError("normal: must be a non-zero vector")
        self.normal = n / np.linalg.norm(n)
        u, v = _orthonormal_pair(self.normal)
        self._ru = (self.radius * u).tolist()
        self._rv = (self.radius * v).tolist()
        self._c = self.center.tolist()

    def _jet_scalar(self, s: float) -> np.ndarray:
        c, sn = math.cos(s), math.sin(s)
        ru, rv, cc = self._ru, self._rv, self._c
        a0, a1, a2 = c * ru[0] + sn * rv[0], c * ru[1] + sn * rv[1], c * ru[2] + sn * rv[2]
        b0, b1, b2 = c * rv[0] - sn * ru[0], c * rv[1] - sn * ru[1], c * rv[2] - sn * ru[2]
        return np.array(
            (
                (cc[0] + a0, cc[1] + a1, cc[2] + a2),
                (b0, b1, b2),
                (-a0, -a1, -a2),
                (-b0, -b1, -b2),
                (a0, a1, a2),
                (b0, b1, b2),
            )
        )

    def jet2(self, s: float) -> list[list[float]]:
        c, sn = math.cos(s), math.sin(s)
        ru, rv, cc = self._ru, self._rv, self._c
        a0, a1, a2 = c * ru[0] + sn * rv[0], c * ru[1] + sn * rv[1], c * ru[2] + sn * rv[2]
        return [
            [cc[0] + a0, cc[1] + a1, cc[2] + a2],
            [c * rv[0] - sn * ru[0], c * rv[1] - sn * ru[1], c * rv[2] - sn * ru[2]],
            [-a0, -a1, -a2],
        ]

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, ALL_ROWS)

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        c, sn = np.cos(s), np.sin(s)
        ru, rv, cc = self._ru, self._rv, self._c
        a = [c * ru[i] + sn * rv[i] for i in range(3)]
        b = [c * rv[i] - sn * ru[i] for i in range(3)]
        jet = [[cc[i] + a[i] for i in range(3)], b, [-x for x in a], [-x for x in b], a, b]
        return stack_rows(jet[rows], s)

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        out = self.radius * arr
        return float(out) if arr.ndim == 0 else out

    @property
    def length(self) -> float:
        return 2.0 * math.pi * self.radius


class Helix(Path):
    """Helix about the vertical axis through ``center``:
    eta(s) = center + (R cos s, R sin s, pitch s / (2 pi)), s in [0, 2 pi turns], open.

    ``pitch`` is the climb per turn (m, may be negative); the climb angle is
    atan(pitch / (2 pi R)), constant.
    """

    def __init__(
        self,
        radius: float,
        pitch: float,
        turns: float = 2.0,
        center: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        t = as_number(turns, "turns", positive=True)
        super().__init__((0.0, 2.0 * math.pi * t), closed=False)
        self.radius = as_number(radius, "radius", positive=True)
        self.pitch = as_number(pitch, "pitch")
        self.turns = t
        self.center = as_point(center, "center")
        self._c = self.center.tolist()
        self._rate = self.pitch / (2.0 * math.pi)

    def _jet_scalar(self, s: float) -> np.ndarray:
        r, c0 = self.radius, self._c
        c, sn = r * math.cos(s), r * math.sin(s)
        k = self._rate
        return np.array(
            (
                (c0[0] + c, c0[1] + sn, c0[2] + k * s),
                (-sn, c, k),
                (-c, -sn, 0.0),
                (sn, -c, 0.0),
                (c, sn, 0.0),
                (-sn, c, 0.0),
            )
        )

    def jet2(self, s: float) -> list[list[float]]:
        r, c0 = self.radius, self._c
        c, sn = r * math.cos(s), r * math.sin(s)
        k = self._rate
        return [[c0[0] + c, c0[1] + sn, c0[2] + k * s], [-sn, c, k], [-c, -sn, 0.0]]

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, ALL_ROWS)

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        r, c0, k = self.radius, self._c, self._rate
        c, sn = r * np.cos(s), r * np.sin(s)
        jet = [
            (c0[0] + c, c0[1] + sn, c0[2] + k * s),
            (-sn, c, k),
            (-c, -sn, 0.0),
            (sn, -c, 0.0),
            (c, sn, 0.0),
            (-sn, c, 0.0),
        ]
        return stack_rows(jet[rows], s)

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        out = math.hypot(self.radius, self._rate) * arr
        return float(out) if arr.ndim == 0 else out


class _RowsPath(Path):
    """A path whose jet rows come from one formula ``_rows(s, m, full)`` written for both ``math``
    and ``numpy``."""

    @abstractmethod
    def _rows(self, s: Any, m: Any, full: bool = True) -> list[tuple[Any, Any, Any]]:
        """The six jet rows at ``s`` with the math module ``m`` (only eta, eta', eta'' unless
        ``full``)."""

    def _jet_scalar(self, s: float) -> np.ndarray:
        return np.array(self._rows(s, math))

    def _jet_flat(self, s: float) -> list[float]:
        r0, r1, r2, r3, r4, r5 = self._rows(s, math)
        return [*r0, *r1, *r2, *r3, *r4, *r5]

    def jet2(self, s: float) -> list[list[float]]:
        return self._rows(s, math, False)

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, ALL_ROWS)

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        return stack_rows(self._rows(s, np, rows.stop is None or not 0 <= rows.stop <= 3)[rows], s)


class FigureEight(_RowsPath):
    """3D figure-eight (lemniscate of Gerono with varying altitude), closed, s in [0, 2 pi):
    eta(s) = center + (a sin s, (b/2) sin 2s, h cos s).

    Seen from above it crosses itself at the centre (s = 0 and s = pi), but there the altitudes
    are center_z + h and center_z - h, so the 3D curve does not cross itself (``height`` > 0).
    Its tangent is never vertical.
    """

    def __init__(
        self,
        a: float = 2.0,
        b: float = 2.0,
        height: float = 0.5,
        center: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        super().__init__((0.0, 2.0 * math.pi), closed=True)
        self.a = as_number(a, "a", positive=True)
        self.b = as_number(b, "b", positive=True)
        self.height = as_number(height, "height", positive=True)
        self.center = as_point(center, "center")
        self._c = self.center.tolist()

    def _rows(self, s: Any, m: Any, full: bool = True) -> list[tuple[Any, Any, Any]]:
        a, hb, h, c0 = self.a, 0.5 * self.b, self.height, self._c
        s1, c1 = m.sin(s), m.cos(s)
        s2, c2 = m.sin(2.0 * s), m.cos(2.0 * s)
        rows = [
            (c0[0] + a * s1, c0[1] + hb * s2, c0[2] + h * c1),
            (a * c1, 2.0 * hb * c2, -h * s1),
            (-a * s1, -4.0 * hb * s2, -h * c1),
        ]
        if full:
            rows += [(-a * c1, -8.0 * hb * c2, h * s1), (a * s1, 16.0 * hb * s2, h * c1),
                     (a * c1, 32.0 * hb * c2, -h * s1)]
        return rows


class Viviani(_RowsPath):
    """Viviani's curve, the intersection of the sphere |P - center| = 2a with the cylinder
    (x - cx - a)^2 + (y - cy)^2 = a^2: closed, s in [0, 4 pi),
    eta(s) = center + (a (1 + cos s), a sin s, 2 a sin(s / 2)).

    Note: the curve crosses itself at center + (2a, 0, 0) (s = 0 and s = 2 pi, with different
    tangents); near that point the closest point is not unique and the path follower relies on
    the warm-started projection staying on its branch. Its climb angle is at most 45 degrees.
    """

    def __init__(self, a: float = 1.0, center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        super().__init__((0.0, 4.0 * math.pi), closed=True)
        self.a = as_number(a, "a", positive=True)
        self.center = as_point(center, "center")
        self._c = self.center.tolist()

    def _rows(self, s: Any, m: Any, full: bool = True) -> list[tuple[Any, Any, Any]]:
        a, c0 = self.a, self._c
        s1, c1 = m.sin(s), m.cos(s)
        sh, ch = m.sin(0.5 * s), m.cos(0.5 * s)
        rows = [
            (c0[0] + a * (1.0 + c1), c0[1] + a * s1, c0[2] + 2.0 * a * sh),
            (-a * s1, a * c1, a * ch),
            (-a * c1, -a * s1, -0.5 * a * sh),
        ]
        if full:
            rows += [(a * s1, -a * c1, -0.25 * a * ch), (a * c1, a * s1, 0.125 * a * sh),
                     (-a * s1, a * c1, 0.0625 * a * ch)]
        return rows


# ------------------------------------------------------------ yaw reference
