"""Vehicle parameters, mixing (eq. 4, Statement 2), the plant (eqs. 4, 8) and disturbances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.flight import disturbances as dist
from quadpath.flight.plant import Plant, hover_state
from quadpath.flight.vehicle import (
    MIXING,
    Vehicle,
    controls_to_forces,
    crazyflie,
    forces_to_controls,
    one_kg,
    preset,
)

G = 9.81


# --------------------------------------------------------------------------- vehicle, mixing
def test_presets_match_the_reference_parameters():
    cf = crazyflie()
    assert cf.m == 0.030 and cf.Fmax == 0.144
    assert cf.thrust_to_weight() == pytest.approx(1.957, abs=1e-3)
    assert cf.C_rho == pytest.approx(0.0339 / 2.89e-5)
    big = one_kg()
    assert big.thrust_to_weight() == pytest.approx(4 * 9.18 / (1.2 * G))
    assert big.l_arm == pytest.approx(0.16 / math.sqrt(2))
    assert preset("crazyflie") == cf
    with pytest.raises(ValueError, match="vehicle"):
        preset("jumbo")


@pytest.mark.parametrize("field", ["m", "l_arm", "J0", "Jpsi", "C_rho", "Fmax"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_vehicle_rejects_bad_parameters(field, bad):
    kwargs = {"m": 1.0, "l_arm": 0.1, "J0": 0.01, "Jpsi": 0.01, "C_rho": 0.5, "Fmax": 5.0}
    kwargs[field] = bad
    with pytest.raises(ValueError, match=field):
        Vehicle(**kwargs)


def test_mixing_inverse_and_hover():
    assert np.allclose(MIXING @ MIXING.T, 4 * np.eye(4))
    v = one_kg()
    rng = np.random.default_rng(1)
    for _ in range(20):
        F = rng.uniform(0, 9, 4)
        u = forces_to_controls(v, F, G)
        assert np.allclose(controls_to_forces(v, u, G), F, rtol=1e-14, atol=1e-12)
    assert np.allclose(controls_to_forces(v, np.zeros(4), G), v.hover_force(G))
    with pytest.raises(ValueError, match="F"):
        forces_to_controls(v, [1, 2, 3])


def test_mixing_signs_match_the_plant():
    """Positive u3 (pitch) from rotors 3 and 4, positive u4 (roll) from rotors 2 and 3,
    positive u2 (yaw) from rotors 1 and 3, as eq. 4's matrix A says."""
    v = one_kg()
    h = v.hover_force(G)
    u = forces_to_controls(v, [h, h, h + 0.1, h + 0.1], G)
    assert u[2] > 0 and abs(u[1]) < 1e-12 and abs(u[3]) < 1e-12
    u = forces_to_controls(v, [h, h + 0.1, h + 0.1, h], G)
    assert u[3] > 0 and abs(u[1]) < 1e-12 and abs(u[2]) < 1e-12
    u = forces_to_controls(v, [h + 0.1, h, h + 0.1, h], G)
    assert u[1] > 0 and abs(u[2]) < 1e-12 and abs(u[3]) < 1e-12


# --------------------------------------------------------------------------- plant
def test_hover_is_an_equilibrium():
    v = crazyflie()
    plant = Plant(v)
    x = hover_state(1.0, 2.0, 3.0, yaw=0.7)
    F = [v.hover_force()] * 4
    for i in range(500):
        x = plant.step(i * 1e-3, x, F, 1e-3)
    assert np.allclose(x, hover_state(1.0, 2.0, 3.0, yaw=0.7), atol=1e-12)


def test_free_fall_and_constant_angular_acceleration_are_exact():
    """RK4 is exact on polynomials of degree <= 4: free fall and a constant yaw acceleration."""
    v = one_kg()
    plant = Plant(v, limit_forces=False)
    x = hover_state(z=10.0)
    h = v.hover_force()
    F = [h + 0.05, h - 0.05, h + 0.05, h - 0.05]  # hover thrust, yaw torque only
    u2 = forces_to_controls(v, F, G)[1]
    x0 = hover_state(z=10.0)
    for i in range(100):
        x0 = plant.step(i * 0.01, x0, [0.0] * 4, 0.01)
        x = plant.step(i * 0.01, x, F, 0.01)
    assert x0[2] == pytest.approx(10.0 - 0.5 * G * 1.0**2, abs=1e-10)
    assert x[6] == pytest.approx(0.5 * u2 * 1.0**2, rel=1e-12)
    assert x[9] == pytest.approx(u2 * 1.0, rel=1e-12)
    assert abs(x[2] - 10.0) < 1e-12  # level, hover thrust: no vertical motion


def test_tilted_thrust_direction_follows_eq_8():
    v = one_kg()
    plant = Plant(v, limit_forces=False)
    phi, theta, psi = 0.4, 0.2, -0.1
    state = [0, 0, 0, 0, 0, 0, phi, theta, psi, 0, 0, 0]
    F = [2.0, 3.0, 4.0, 5.0]
    d = sum(F) / v.m
    dx = plant.derivative(0.0, state, F)
    r = np.array([
        math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
        math.sin(phi) * math.sin(theta) * math.cos(psi) - math.cos(phi) * math.sin(psi),
        math.cos(theta) * math.cos(psi),
    ])
    assert np.allclose(dx[3:6], r * d - np.array([0, 0, G]), rtol=1e-14)
    # r is the third column of Rz(phi) Ry(theta) Rx(psi)
    def rz(a): return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    def ry(a): return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    def rx(a): return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    assert np.allclose((rz(phi) @ ry(theta) @ rx(psi))[:, 2], r)
    assert np.allclose(dx[9:12], forces_to_controls(v, F, G)[1:])


def test_rk4_is_fourth_order():
    v = one_kg()
    plant = Plant(v, limit_forces=False)
    h0 = v.hover_force()
    F = [h0 - 0.01, h0 + 0.02, h0 + 0.03, h0 - 0.005]

    def run(n):
        x = hover_state()
        x[9] = 0.5
        for i in range(n):
            x = plant.step(i * 2.0 / n, x, F, 2.0 / n)
        return np.array(x)

    ref = run(4000)
    e1 = np.max(np.abs(run(100) - ref))
    e2 = np.max(np.abs(run(200) - ref))
    assert 12.0 < e1 / e2 < 20.0


def test_rotor_limits_clip_before_acting():
    v = crazyflie()
    plant = Plant(v)
    assert plant.clip([-1.0, 0.05, 0.2, 0.144]) == (0.0, 0.05, 0.144, 0.144)
    free = Plant(v, limit_forces=False)
    assert free.clip([-1.0, 0.05, 0.2, 0.1]) == (-1.0, 0.05, 0.2, 0.1)
    x = plant.step(0.0, hover_state(), [1.0] * 4, 0.01)
    assert x[5] == pytest.approx((4 * 0.144 / v.m - G) * 0.01, rel=1e-12)


def test_plant_rejects_bad_arguments():
    with pytest.raises(ValueError, match="vehicle"):
        Plant("crazyflie")
    with pytest.raises(ValueError, match="g"):
        Plant(crazyflie(), g=-1.0)
    with pytest.raises(ValueError, match="external_force"):
        Plant(crazyflie(), external_force=3.0)


# --------------------------------------------------------------------------- disturbances
def test_external_force_accelerates_by_f_over_m():
    v = one_kg()
    plant = Plant(v, external_force=dist.ForceDisturbance(dist.Constant([1.2, -2.4, 0.0])))
    dx = plant.derivative(0.0, hover_state(), [v.hover_force()] * 4)
    assert np.allclose(dx[3:6], [1.0, -2.0, 0.0], atol=1e-12)


def test_wind_acts_through_linear_drag():
    wind = dist.Wind(dist.Step([2.0, 0.0, 0.0], t_step=5.0), drag=0.1)
    assert wind(4.9, (0, 0, 0), (0, 0, 0)) == (0.0, 0.0, 0.0)
    assert np.allclose(wind(5.0, (0, 0, 0), (0.5, 1.0, 0.0)), [0.15, -0.1, 0.0])
    total = dist.combine(wind, dist.ForceDisturbance(dist.Constant([0, 0, 1.0])))
    assert np.allclose(total(6.0, (0, 0, 0), (0, 0, 0)), [0.2, 0.0, 1.0])
    assert dist.combine(None) is None


def test_profiles():
    s = dist.Sinusoid([1.0, 0.0, 2.0], frequency=0.5, phase=0.0, offset=[0, 1, 0])
    assert np.allclose(s(0.5), [math.sin(0.5 * math.pi), 1.0, 2 * math.sin(0.5 * math.pi)])
    g1 = dist.Gust([0.5, 0.5, 0.1], tau=0.5, duration=200.0, seed=3)
    g2 = dist.Gust([0.5, 0.5, 0.1], tau=0.5, duration=200.0, seed=3)
    g3 = dist.Gust([0.5, 0.5, 0.1], tau=0.5, duration=200.0, seed=4)
    ts = np.arange(0, 200, 0.05)
    a = np.array([g1(t) for t in ts])
    assert np.array_equal(a, np.array([g2(t) for t in ts]))
    assert not np.array_equal(a, np.array([g3(t) for t in ts]))
    assert np.allclose(a.std(axis=0), [0.5, 0.5, 0.1], rtol=0.2)
    # continuous in time (linear interpolation), held after the end
    assert np.allclose(g1(10.004), g1(10.005), atol=1e-2)
    assert g1(500.0) == g1(1000.0)
    with pytest.raises(ValueError, match="value"):
        dist.Constant([1.0, 2.0])
    with pytest.raises(ValueError, match="t_step"):
        dist.Step([1, 0, 0], t_step=-1.0)


def test_parameter_mismatch_and_noise():
    v = crazyflie()
    plant_vehicle = dist.ParameterMismatch(mass=1.2, inertia=0.8).apply(v)
    assert plant_vehicle.m == pytest.approx(1.2 * v.m)
    assert plant_vehicle.J0 == pytest.approx(0.8 * v.J0)
    assert plant_vehicle.C_rho == pytest.approx(v.C_rho)
    with pytest.raises(ValueError, match="mass"):
        dist.ParameterMismatch(mass=0.0)
    noise = dist.MeasurementNoise(position=0.01, yaw=0.002, seed=7)
    a = np.array([noise(1.0, 2.0, 3.0, 0.5) for _ in range(5000)])
    noise.reset()
    b = np.array([noise(1.0, 2.0, 3.0, 0.5) for _ in range(5000)])
    assert np.array_equal(a, b)
    assert np.allclose(a.mean(axis=0), [1, 2, 3, 0.5], atol=1e-3)
    assert np.allclose(a.std(axis=0), [0.01, 0.01, 0.01, 0.002], rtol=0.05)
    with pytest.raises(ValueError, match="position"):
        dist.MeasurementNoise(position=-1.0)


@pytest.mark.parametrize("wind", [False, True])
def test_specialised_rk4_equals_the_generic_one(wind):
    ext = dist.Wind(dist.Sinusoid([1.0, 2.0, 0.5], 0.3), drag=0.01) if wind else None
    plant = Plant(crazyflie(), limit_forces=False, external_force=ext)
    x = [0.1, 0.2, 1.0, 0.3, -0.2, 0.1, 0.4, 0.1, -0.05, 0.2, -0.3, 0.1]
    F = (0.07, 0.075, 0.072, 0.071)
    a = plant.steps(0.3, x, F, 1e-3, 50)
    b = plant.steps_generic(0.3, x, F, 1e-3, 50)
    assert np.allclose(a, b, rtol=1e-15, atol=1e-15)
