"""bench/gust_limit.py: the linear sampled loop of one channel and the lower bound for any law
(docs/robustness.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench.gust_limit as gl


def test_the_bound_is_below_every_observer_gain_and_the_state_feedback():
    bound = gl.rms(gl.kalman_bound())["speed"]
    assert bound > 0
    for k in (20.0, 30.0, 60.0, 120.0):
        assert gl.rms(gl.loop("observer", k=k))["speed"] > bound
    assert gl.rms(gl.loop("state"))["speed"] > bound


def test_the_bound_shrinks_with_the_noise():
    values = [gl.rms(gl.kalman_bound(noise=n))["speed"] for n in (1e-3, 5e-4, 1e-4)]
    assert values[0] > values[1] > values[2] > 0


def test_a_faster_observer_rejects_more_gust_and_passes_more_noise():
    gust = [gl.rms(gl.loop("observer", k=k, noise=0.0))["speed"] for k in (30.0, 60.0, 120.0)]
    noise = [gl.rms(gl.loop("observer", k=k, sigma_a=0.0))["u"] for k in (30.0, 60.0, 120.0)]
    assert gust[0] > gust[1] > gust[2]
    assert noise[0] < noise[1] < noise[2]


def test_without_gust_and_noise_the_loop_is_at_rest_and_the_state_feedback_ignores_noise():
    assert gl.rms(gl.loop("observer", sigma_a=0.0, noise=0.0))["speed"] == pytest.approx(0.0, abs=1e-12)
    assert gl.rms(gl.loop("state", sigma_a=0.0))["speed"] == pytest.approx(0.0, abs=1e-12)


def test_the_rms_agrees_with_the_linear_monte_carlo():
    lp = gl.loop("observer")
    sigma = gl.rms(lp)["speed"]
    peak = gl.max_speed_error(lp, window=0.0, runs=4000, seed=1)  # the stationary draw: |N(0, sigma)|
    assert np.sqrt(np.mean(peak**2)) == pytest.approx(sigma, rel=0.05)


def test_the_step_response_of_the_observer_law_returns_to_zero_and_eq21_keeps_an_error():
    peak_obs, (h_obs, _) = gl.step_and_turn("observer")
    peak_sf, (h_sf, _) = gl.step_and_turn("state")
    assert 0 < peak_obs < peak_sf
    assert h_obs < h_sf  # the observer law rejects a slowly turning wind, eq. 21 only filters it
    assert math.isfinite(h_obs)


def test_bad_law_name():
    with pytest.raises(ValueError, match="law"):
        gl.loop("oracle")


def test_no_shaped_design_beats_the_bound():
    bound = gl.rms(gl.kalman_bound())["speed"]
    for rho in (1e-12, 1e-10, 1e-8):
        assert gl.rms(gl.lqg_law(rho))["speed"] > bound
    assert gl.rms(gl.gust_kalman_law())["speed"] > bound
    assert gl.rms(gl.loop("observer", a=gl.butterworth_a(1.0)))["speed"] > bound


def test_the_lqg_trades_speed_error_for_input_noise_and_rests_without_disturbances():
    speed = [gl.rms(gl.lqg_law(rho))["speed"] for rho in (1e-8, 1e-10, 1e-12)]
    u = [gl.rms(gl.lqg_law(rho, sigma_a=0.0))["u"] for rho in (1e-8, 1e-10, 1e-12)]
    assert speed[0] > speed[1] > speed[2]
    assert u[0] < u[1] < u[2]
    assert gl.rms(gl.lqg_law(1e-10, sigma_a=0.0, noise=0.0))["speed"] == pytest.approx(0.0, abs=1e-12)
    assert gl.rms(gl.gust_kalman_law(sigma_a=0.0, noise=0.0))["speed"] == pytest.approx(0.0, abs=1e-12)


def test_the_butterworth_polynomial_has_its_poles_on_the_circle():
    roots = np.roots([1.0, *gl.butterworth_a(2.0)])
    assert np.allclose(np.abs(roots), 2.0)
    assert np.all(roots.real < 0)
    angles = np.sort(np.abs(np.angle(roots)))
    assert np.allclose(angles, np.pi * np.array([0.6, 0.6, 0.8, 0.8, 1.0]))
