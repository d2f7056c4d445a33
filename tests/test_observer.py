"""Extended high-gain observer: exact ZOH discretization, stability and accuracy up to k dt = 0.5,
and the tuning helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.observer import ObserverBank, continuous_matrices, discretize, discretize_direct
from quadpath.tuning import Gains, default_gains, gamma_from_poles, observer_coefficients

A5 = observer_coefficients()


def _rk4_observer(a, k, dt, z, y, bu, n=2000):
    """Continuous observer with y and bu held, integrated over dt by fine RK4."""
    Ao, L, e4 = continuous_matrices(a, k)
    h = dt / n
    f = lambda z: Ao @ z + L * y + e4 * bu
    for _ in range(n):
        k1 = f(z)
        k2 = f(z + 0.5 * h * k1)
        k3 = f(z + 0.5 * h * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


@pytest.mark.parametrize("k,dt", [(20.0, 0.002), (100.0, 0.002), (250.0, 0.002), (500.0, 0.001)])
def test_zoh_matrices_are_the_exact_solution(k, dt):
    """One sample of the discrete observer equals the continuous observer with held inputs."""
    Ad, By, Bu = discretize(A5, k, dt)
    rng = np.random.default_rng(0)
    z0 = rng.normal(size=5) * k ** np.arange(5)  # derivatives scale with k
    y, bu = 0.3, 2.0
    exact = _rk4_observer(A5, k, dt, z0, y, bu)
    disc = Ad @ z0 + By * y + Bu * bu
    scale = np.abs(z0) + np.abs(exact) + k ** np.arange(5)
    assert np.max(np.abs(disc - exact) / scale) < 1e-10


def test_scaled_discretization_agrees_with_the_raw_expm():
    for k, dt in [(20.0, 0.002), (50.0, 0.002)]:
        for a, b in zip(discretize(A5, k, dt), discretize_direct(A5, k, dt)):
            assert np.allclose(a, b, rtol=1e-8, atol=1e-12 * np.max(np.abs(a)))


@pytest.mark.parametrize("kdt", [0.01, 0.1, 0.5, 1.0, 3.0])
def test_discrete_observer_is_stable(kdt):
    Ad, _, _ = discretize(A5, 100.0, kdt / 100.0)
    # poles of (p+1)^5 at -k: a 5-fold eigenvalue exp(-k dt); the spectral radius must be < 1.
    rho = np.max(np.abs(np.linalg.eigvals(Ad)))
    assert rho < 1.0
    assert rho == pytest.approx(math.exp(-kdt), rel=0.05)
    # and no transient blow-up: the powers decay
    P = np.linalg.matrix_power(Ad, int(50 / kdt))
    assert np.max(np.abs(P)) < 1e-6 * np.max(np.abs(Ad))


@pytest.mark.parametrize("kdt", [0.04, 0.5])
def test_many_samples_equal_the_continuous_observer_on_held_inputs(kdt):
    """200 samples with random held (y, bu): the discrete bank equals the continuous observer
    driven by the staircase inputs (no accumulation of discretization error)."""
    k = 100.0
    dt = kdt / k
    bank = ObserverBank(A5, k, dt)
    rng = np.random.default_rng(2)
    z = rng.normal(size=(4, 5))
    bank.reset(z)
    z_cont = z[1].copy()
    for _ in range(200):
        y, bu = rng.normal(size=4), rng.normal(size=4) * k**3
        bank.update(y, bu)
        z_cont = _rk4_observer(A5, k, dt, z_cont, y[1], bu[1], n=200)
    scale = k ** np.arange(5)
    assert np.max(np.abs(bank.z[1] - z_cont) / scale) < 1e-9


def _sine_errors(k, dt, w=0.5, t_end=8.0):
    bank = ObserverBank(A5, k, dt)
    bank.reset(np.zeros((4, 5)))
    errs = np.zeros(5)
    for i in range(int(t_end / dt)):
        t = i * dt
        bu = 0.01 * math.cos(t)  # a known input: sigma^ must converge to y^(4) - bu
        bank.update(np.full(4, math.sin(w * t)), np.full(4, bu))
        t1 = t + dt
        truth = [math.sin(w * t1), w * math.cos(w * t1), -(w**2) * math.sin(w * t1),
                 -(w**3) * math.cos(w * t1), w**4 * math.sin(w * t1) - 0.01 * math.cos(t1)]
        if t1 > 4.0:
            errs = np.maximum(errs, np.abs(bank.z[2] - truth))
    return errs


def test_observer_estimates_derivatives_and_the_lumped_term():
    """y = sin(t/2) sampled: with a fast sample (k dt = 0.002) the estimates of y', y'', y^(3)
    and of the lumped sigma = y^(4) - bu are close to the continuous observer's; at k dt = 0.04
    (500 Hz, k = 20) the held measurement's intra-sample ramp biases the high derivatives,
    an error proportional to the rate of the measured signal that shrinks with dt."""
    fine = _sine_errors(20.0, 1e-4)
    assert np.all(fine < [1e-4, 1e-4, 1e-3, 5e-3, 0.02]), fine
    coarse = _sine_errors(20.0, 2e-3)
    mid = _sine_errors(20.0, 5e-4)
    assert np.all(mid < coarse) and np.all(fine[1:] < mid[1:])
    assert np.all(coarse < [1e-3, 2e-3, 0.03, 0.3, 1.0]), coarse


def test_observer_rejects_bad_input():
    with pytest.raises(ValueError, match="a"):
        discretize([1, 2, 3], 10.0, 0.01)
    with pytest.raises(ValueError, match="Hurwitz"):
        discretize([-5, 10, 10, 5, 1], 10.0, 0.01)
    with pytest.raises(ValueError, match="k"):
        discretize(A5, -1.0, 0.01)
    with pytest.raises(ValueError, match="dt"):
        discretize(A5, 10.0, 0.0)
    bank = ObserverBank(A5, 10.0, 0.01)
    with pytest.raises(ValueError, match="z0"):
        bank.reset(np.zeros((4, 4)))


# --------------------------------------------------------------------------- tuning
def test_gamma_from_poles():
    assert gamma_from_poles(lam=2.0) == (16.0, 32.0, 24.0, 8.0)  # (p + 2)^4
    g = gamma_from_poles(poles=[-1, -2, -3 + 1j, -3 - 1j])
    assert np.allclose(np.poly([-1, -2, -3 + 1j, -3 - 1j]).real, [1, g[3], g[2], g[1], g[0]])
    with pytest.raises(ValueError, match="poles"):
        gamma_from_poles(poles=[-1, -2, 3, -4])
    with pytest.raises(ValueError, match="conjugate"):
        gamma_from_poles(poles=[-1, -2, -3 + 1j, -3])
    with pytest.raises(ValueError, match="exactly one"):
        gamma_from_poles()


def test_observer_coefficients_and_gains():
    assert observer_coefficients() == (5.0, 10.0, 10.0, 5.0, 1.0)
    a = observer_coefficients([-1, -2, -3, -4, -5])
    assert np.allclose(np.roots([1, *a]), [-5, -4, -3, -2, -1])
    g = default_gains()
    assert len(g.N) == 4 and g.k > 0
    assert Gains(gamma=g.gamma, a=g.a, k=g.k, N=7.0).N == (7.0,) * 4
    with pytest.raises(ValueError, match="gamma"):
        Gains(gamma=(1, -1, 1, 1), a=g.a, k=1.0, N=1.0)
    with pytest.raises(ValueError, match="N"):
        Gains(gamma=g.gamma, a=g.a, k=1.0, N=(1, 2))
    with pytest.raises(ValueError, match="k"):
        Gains(gamma=g.gamma, a=g.a, k=0.0, N=1.0)


@pytest.mark.parametrize("kdt", [0.04, 0.5])
def test_ramp_matrices_are_exact_for_a_linearly_moving_measurement(kdt):
    """discretize_ramp: y moving linearly from y0 to y1 over the sample, bu held."""
    from quadpath.observer import discretize_ramp

    k = 100.0
    dt = kdt / k
    Ad, By0, By1, Bu = discretize_ramp(A5, k, dt)
    Ad_z, By_z, Bu_z = discretize(A5, k, dt)
    assert np.allclose(Ad, Ad_z, rtol=1e-13, atol=0) and np.allclose(Bu, Bu_z, rtol=1e-13)
    assert np.allclose(By0 + By1, By_z, rtol=1e-12)
    Ao, L, e4 = continuous_matrices(A5, k)
    rng = np.random.default_rng(4)
    z0 = rng.normal(size=5) * k ** np.arange(5)
    y0, y1, bu = 0.2, -0.4, 3.0 * k**3
    n = 4000
    h = dt / n
    z = z0.copy()
    for i in range(n):
        t = i * h
        def f(z, t):
            return Ao @ z + L * (y0 + (y1 - y0) * t / dt) + e4 * bu
        k1 = f(z, t)
        k2 = f(z + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(z + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(z + h * k3, t + h)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    disc = Ad @ z0 + By0 * y0 + By1 * y1 + Bu * bu
    assert np.max(np.abs(disc - z) / k ** np.arange(5)) < 1e-9
