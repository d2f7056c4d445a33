"""Disturbances tabulated for a sampled flight, so that a flight engine in C receives arrays.

- :func:`noise_table`: the additive measurement noise of every controller sample, the same
  random stream as calling :class:`quadpath.flight.disturbances.MeasurementNoise` once per sample
  (``x + position n_x``, ..., ``yaw + yaw n_yaw``, standard normals popped from 4096-number blocks).
- :func:`force_table`: the external force entries of a plant (:class:`ForceDisturbance` in N,
  :class:`Wind` through linear drag, or their :func:`combine`) as their time profiles evaluated at
  the three RK4 stage times ``t_i, t_i + h/2, t_i + h`` of every plant step, with the times
  computed as :meth:`quadpath.flight.plant.Plant.steps` computes them (``t = k dt``,
  ``t_i = t + i h``); the velocity-dependent drag ``drag (w - V)`` is left to the integrator.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from quadpath.flight.disturbances import Constant, ForceDisturbance, Gust, MeasurementNoise, Step, Wind

__all__ = ["force_table", "noise_table"]

_BLOCK = 1024  # samples per block of 4 * 1024 normals (MeasurementNoise)


def noise_table(noise: MeasurementNoise | None, n_samples: int) -> np.ndarray | None:
    """(n_samples, 4) noise added to the measured (x, y, z, yaw), or None without noise."""
    if noise is None:
        return None
    if type(noise) is not MeasurementNoise:
        raise ValueError(f"noise: the C engine tabulates quadpath.flight.disturbances.MeasurementNoise, "
                         f"got {type(noise).__name__}")
    rng = np.random.default_rng(noise.seed)
    blocks = []
    for _ in range(math.ceil(n_samples / _BLOCK)):
        # MeasurementNoise pops from the end: nyaw, nz, ny, nx = b[-1], b[-2], b[-3], b[-4]
        b = rng.standard_normal(4 * _BLOCK)[::-1].reshape(_BLOCK, 4)
        blocks.append(b[:, ::-1])
    normals = np.concatenate(blocks)[:n_samples] if blocks else np.zeros((0, 4))
    return normals * np.array([noise.position, noise.position, noise.position, noise.yaw])


def _entries(force) -> list:
    parts = getattr(force, "parts", None)
    if parts is not None:  # disturbances.combine
        return [e for p in parts for e in _entries(p)]
    if isinstance(force, (ForceDisturbance, Wind)):
        return [force]
    raise ValueError("plant.external_force: the C engine tabulates ForceDisturbance and Wind "
                     f"entries (or their combine), got {type(force).__name__}")


def force_table(force, n_samples: int, dt: float, substeps: int,
                h: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(drag (E,), profile (E, steps, 3, 3))`` of the plant's external force over
    ``(n_samples - 1) substeps`` plant steps, or None without one; ``drag < 0`` marks a force
    entry (profile in N), ``drag >= 0`` a wind entry (profile = wind velocity, m/s)."""
    if force is None:
        return None
    entries = _entries(force)
    grid = (int(n_samples), float(dt), int(substeps), float(h))
    times = _stage_times(*grid)
    drag = np.empty(len(entries))
    profile = np.empty((len(entries), *times.shape, 3))
    for e, entry in enumerate(entries):
        drag[e] = entry.drag if isinstance(entry, Wind) else -1.0
        _profile_values(entry.profile, grid, profile[e])
    return drag, profile


@functools.lru_cache(maxsize=8)
def _stage_times(n_samples: int, dt: float, substeps: int, h: float) -> np.ndarray:
    """(steps, 3) RK4 stage times ``t_i, t_i + h/2, t_i + h`` of every plant step (read-only;
    the same for every flight of a campaign)."""
    k = np.repeat(np.arange(max(0, n_samples - 1)), substeps)
    i = np.tile(np.arange(substeps), max(0, n_samples - 1))
    ti = k * dt + i * h
    h2 = 0.5 * h
    times = np.stack([ti, ti + h2, ti + h], axis=1)
    times.flags.writeable = False
    return times


@functools.lru_cache(maxsize=8)
def _gust_weights(grid: tuple[int, float, int, float], dt: float, n: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where :meth:`quadpath.flight.disturbances.Gust.__call__` reads its ``n`` samples (period
    ``dt``) at the stage times of ``grid`` (:func:`_stage_times`, flat): sample ``i``, ``i + 1``,
    the fraction ``f`` and where it holds the last sample."""
    u = np.maximum(_stage_times(*grid).ravel(), 0.0) / dt
    i = np.minimum(u.astype(np.int64), n - 1)
    weights = i, np.minimum(i + 1, n - 1), (u - i)[:, None], np.flatnonzero(i >= n - 1)
    for a in weights:
        a.flags.writeable = False
    return weights


def _profile_values(p, grid: tuple[int, float, int, float], out: np.ndarray) -> None:
    """``out[...] = p(t)`` for every stage time of ``grid`` (``out``: (steps, 3, 3)): the profile's own
    arithmetic, vectorized for the profiles of quadpath.flight.disturbances whose formula has no
    library function (numpy's sin may differ from math.sin in the last bit), else called per time."""
    times = _stage_times(*grid)
    if isinstance(p, Constant):
        out[...] = p.value
    elif isinstance(p, Step):
        out[...] = p.before
        out[times >= p.t_step] = p.value
    elif isinstance(p, Gust):
        i, i1, f, held = _gust_weights(grid, p.dt, len(p.samples))
        flat = out.reshape(-1, 3)
        a = np.take(p.samples, i, axis=0)
        np.take(p.samples, i1, axis=0, out=flat)
        flat -= a
        flat *= f
        flat += a  # a + f (b - a), as Gust.__call__
        flat[held] = p.samples[-1]
    else:
        out[...] = np.array([p(t) for t in times.ravel().tolist()], dtype=float).reshape(out.shape)
