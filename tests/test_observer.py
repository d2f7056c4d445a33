"""Extended high-gain observer: exact first-order-hold discretization, stability and accuracy up
to k dt = 0.5, the zero-innovation propagation, and the tuning helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.control.observer import (
    ObserverBank,
    continuous_matrices,
    discretize_foh,
    discretize_foh_direct,
    open_loop_matrices,
)
from quadpath.control.tuning import Gains, default_gains, gamma_from_poles, observer_coefficients

A5 = observer_coefficients()


def _rk4_observer(a, k, dt, z, y, bu, n=2000, y1=None):
    """Continuous observer over dt by fine RK4, bu held, y held (y1 None) or ramping linearly
    from y to y1."""
    Ao, L, e4 = continuous_matrices(a, k)
    h = dt / n
    y1 = y if y1 is None else y1

    def f(z, t):
        return Ao @ z + L * (y + (y1 - y) * t / dt) + e4 * bu

    for i in range(n):
        t = i * h
        k1 = f(z, t)
        k2 = f(z + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(z + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(z + h * k3, t + h)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


@pytest.mark.parametrize("k,dt", [(20.0, 0.002), (100.0, 0.002), (250.0, 0.002), (500.0, 0.001)])
def test_foh_matrices_are_the_exact_solution(k, dt):
    """One sample of the discrete observer equals the continuous observer with the measurement
    ramping from y0 to y1 and bu held (architecture step 6), up to k dt = 0.5."""
    Ad, By0, By1, Bu = discretize_foh(A5, k, dt)
    rng = np.random.default_rng(0)
    z0 = rng.normal(size=5) * k ** np.arange(5)  # derivatives scale with k
    y0, y1, bu = 0.3, -0.2, 2.0 * k**3
    exact = _rk4_observer(A5, k, dt, z0, y0, bu, y1=y1)
    disc = Ad @ z0 + By0 * y0 + By1 * y1 + Bu * bu
    scale = np.abs(z0) + np.abs(exact) + k ** np.arange(5)
    assert np.max(np.abs(disc - exact) / scale) < 1e-10


def test_scaled_discretization_agrees_with_the_raw_expm():
    for k, dt in [(20.0, 0.002), (50.0, 0.002)]:
        for a, b in zip(discretize_foh(A5, k, dt), discretize_foh_direct(A5, k, dt)):
            assert np.allclose(a, b, rtol=1e-8, atol=1e-12 * np.max(np.abs(a)))


def test_open_loop_matrices_are_the_chain_of_integrators():
    """Zero innovation (a bad sample): z' = shift z + e4 bu, exactly."""
    from scipy.linalg import expm

    dt = 0.002
    T, c = open_loop_matrices(dt)
    M = np.zeros((6, 6))
    M[np.arange(4), np.arange(1, 5)] = 1.0
    M[3, 5] = 1.0
    E = expm(M * dt)
    assert np.allclose(T, E[:5, :5], rtol=1e-14, atol=1e-18)
    assert np.allclose(c, E[:5, 5], rtol=1e-12, atol=1e-20)
    bank = ObserverBank(A5, 20.0, dt)
    z = np.arange(20.0).reshape(4, 5)
    bank.reset(z)
    bank.update_open_loop(np.ones(4))
    assert np.allclose(bank.z, z @ T.T + np.outer(np.ones(4), c))


@pytest.mark.parametrize("kdt", [0.01, 0.1, 0.5, 1.0, 3.0])
def test_discrete_observer_is_stable(kdt):
    Ad = discretize_foh(A5, 100.0, kdt / 100.0)[0]
    # poles of (p+1)^5 at -k: a 5-fold eigenvalue exp(-k dt); the spectral radius must be < 1.
    rho = np.max(np.abs(np.linalg.eigvals(Ad)))
    assert rho < 1.0
    assert rho == pytest.approx(math.exp(-kdt), rel=0.05)
    # and no transient blow-up: the powers decay
    P = np.linalg.matrix_power(Ad, int(50 / kdt))
    assert np.max(np.abs(P)) < 1e-6 * np.max(np.abs(Ad))


@pytest.mark.parametrize("kdt", [0.04, 0.5])
def test_many_samples_equal_the_continuous_observer_on_piecewise_linear_inputs(kdt):
    """200 samples with random measurements (linear between samples) and held bu: the discrete
    bank equals the continuous observer (no accumulation of discretization error)."""
    k = 100.0
    dt = kdt / k
    bank = ObserverBank(A5, k, dt)
    rng = np.random.default_rng(2)
    z = rng.normal(size=(4, 5))
    bank.reset(z)
    z_cont = z[1].copy()
    y_prev = rng.normal(size=4)
    for _ in range(200):
        y, bu = rng.normal(size=4), rng.normal(size=4) * k**3
        bank.update(y_prev, y, bu)
        z_cont = _rk4_observer(A5, k, dt, z_cont, y_prev[1], bu[1], n=200, y1=y[1])
        y_prev = y
    scale = k ** np.arange(5)
    assert np.max(np.abs(bank.z[1] - z_cont) / scale) < 1e-9


def _sine_errors(k, dt, w=0.5, t_end=8.0):
    bank = ObserverBank(A5, k, dt)
    bank.reset(np.zeros((4, 5)))
    errs = np.zeros(5)
    y_prev, bu_prev = np.zeros(4), np.full(4, 0.01)
    for i in range(1, int(t_end / dt) + 1):
        t = i * dt
        y = np.full(4, math.sin(w * t))
        bank.update(y_prev, y, bu_prev)
        bu = 0.01 * math.cos(t)  # a known input: sigma^ must converge to y^(4) - bu
        y_prev, bu_prev = y, np.full(4, bu)
        truth = [math.sin(w * t), w * math.cos(w * t), -(w**2) * math.sin(w * t),
                 -(w**3) * math.cos(w * t), w**4 * math.sin(w * t) - 0.01 * math.cos(t)]
        if t > 4.0:
            errs = np.maximum(errs, np.abs(bank.z[2] - truth))
    return errs


def test_observer_estimates_derivatives_and_the_lumped_term():
    """y = sin(t/2) sampled at 500 Hz. k = 20 (k dt = 0.04): the estimates of y, y', y'', y^(3)
    and the lumped sigma = y^(4) - bu are as good as at 5 kHz (what is left is the continuous
    observer's own lag). k = 250 (k dt = 0.5): y and y' are still estimated to 1e-7 and 5e-6,
    but the high-gain estimates of y^(3) and sigma see the kinks of the sampled ramp (its
    deviation from y, dt^2 y''/8, amplified roughly like k^5 dt); at k dt = 0.05 (5 kHz) they
    are accurate again."""
    errs = _sine_errors(20.0, 2e-3)
    fine = _sine_errors(20.0, 2e-4)
    print(f"k = 20: errors at 500 Hz {errs}, at 5 kHz {fine}")
    assert np.all(errs < [1e-7, 2e-6, 1e-4, 2e-3, 0.02]), errs
    assert np.all(np.abs(errs[1:] - fine[1:]) <= 0.05 * fine[1:])
    errs = _sine_errors(250.0, 2e-3)
    fine = _sine_errors(250.0, 2e-4)
    print(f"k = 250: errors at 500 Hz {errs}, at 5 kHz {fine}")
    assert np.all(errs[:2] < [1e-7, 5e-6]) and errs[4] < 10.0
    assert np.all(fine < [1e-8, 1e-8, 1e-6, 1e-4, 2e-3]), fine


def test_observer_rejects_bad_input():
    with pytest.raises(ValueError, match="a"):
        discretize_foh([1, 2, 3], 10.0, 0.01)
    with pytest.raises(ValueError, match="Hurwitz"):
        discretize_foh([-5, 10, 10, 5, 1], 10.0, 0.01)
    with pytest.raises(ValueError, match="k"):
        discretize_foh(A5, -1.0, 0.01)
    with pytest.raises(ValueError, match="dt"):
        discretize_foh(A5, 10.0, 0.0)
    with pytest.raises(ValueError, match="dt"):
        open_loop_matrices(math.nan)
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
