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
    steps = max(0, n_samples - 1) * substeps
    k = np.repeat(np.arange(max(0, n_samples - 1)), substeps)
    i = np.tile(np.arange(substeps), max(0, n_samples - 1))
    ti = k * float(dt) + i * float(h)
    h2 = 0.5 * float(h)
    times = np.stack([ti, ti + h2, ti + float(h)], axis=1)  # (steps, 3)
    drag = np.empty(len(entries))
    profile = np.empty((len(entries), steps, 3, 3))
    for e, entry in enumerate(entries):
        drag[e] = entry.drag if isinstance(entry, Wind) else -1.0
        profile[e] = _profile_values(entry.profile, times)
    return drag, profile


def _profile_values(p, times: np.ndarray) -> np.ndarray:
    """``p(t)`` for every entry of ``times`` (shape + (3,)): the profile's own arithmetic,
    vectorized for the profiles of quadpath.flight.disturbances whose formula has no library
    function (numpy's sin may differ from math.sin in the last bit), else called per time."""
    if isinstance(p, Constant):
        return np.broadcast_to(np.array(p.value), times.shape + (3,))
    if isinstance(p, Step):
        return np.where((times >= p.t_step)[..., None], np.array(p.value), np.array(p.before))
    if isinstance(p, Gust):
        samples = np.array(p._samples)
        u = np.maximum(times, 0.0) / p.dt
        i = np.minimum(u.astype(np.int64), len(samples) - 1)
        f = (u - i)[..., None]
        a, b = samples[i], samples[np.minimum(i + 1, len(samples) - 1)]
        return np.where((i >= len(samples) - 1)[..., None], samples[-1], a + f * (b - a))
    return np.array([p(t) for t in times.ravel().tolist()], dtype=float).reshape(times.shape + (3,))
