"""Unit tests of the robust observer law's parts: the gain-ratio stability window, the reference
and governor, the analytic yaw feed-forward, b0 at the reference flight state, the gate and the
clock check, the default level l and the non-finite state reset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.control import ObserverController, default_gains
from quadpath.control.feedforward import yaw_feedforward
from quadpath.control.gating import ACCEPT, JUMP, N_GAP, N_JUMP, REJECT, Clock, Gate
from quadpath.control.input_gain import default_level, reference_state, reference_thrust, scale_columns
from quadpath.control.margins import gain_ratio_window, spectral_radius
from quadpath.control.reference import (
    OMEGA_R,
    R_MAX,
    Reference,
    governed_speeds,
    governor,
    lateral_acceleration_bound,
)
from quadpath.derive.contract import STATUS, STATUS_NAMES
from quadpath.flight.vehicle import Vehicle, crazyflie, one_kg
from quadpath.normal_form import generated_function
from quadpath.paths import Circle, FigureEight, Helix, Line
from scipy.integrate import quad
from scipy.optimize import brentq

DT = 0.002


def test_statuses_documented():
    assert {STATUS[n] for n in ("REJECTED", "REACQUIRED", "STATE_RESET", "TIMESTAMP_FAULT")} == {4, 5, 6, 7}
    assert set(STATUS_NAMES) == set(STATUS.values())


def test_gain_ratio_window_of_the_default_gains():
    """The sampled loop is stable in a window of c = b/b0 around 1; the paper's b0 at +30 % mass
    (c = (1 - ((mu - 1)/l)^2)/mu at l = 0.5) and inertia x2 / x0.5 (c = 1/2, 2) lie outside it,
    and the window is too narrow for x0.5..x3 under any fixed scaling of b0 (ratio 6)."""
    gains = default_gains()
    lo, hi = gain_ratio_window(gains, DT)
    assert spectral_radius(gains, DT, 1.0) < 1.0
    assert spectral_radius(gains, DT, 0.99 * lo) > 1.0 > spectral_radius(gains, DT, 1.01 * lo)
    assert spectral_radius(gains, DT, 1.01 * hi) > 1.0 > spectral_radius(gains, DT, 0.99 * hi)
    mu = 1.3
    assert (1 - ((mu - 1) / 0.5) ** 2) / mu < lo < 1 / 1.3  # paper b0 at +30 % outside, 1/mu inside
    assert 0.5 < lo and hi < 2.0
    assert hi / lo < 6.0
    # a slower closed loop widens the window (the trade-off the docs describe)
    lo2, hi2 = gain_ratio_window(default_gains(lam=2.0), DT)
    assert lo2 < lo and hi2 > hi


def test_reference_from_rest_to_target_without_overshoot():
    ref = Reference(DT)
    speeds = []
    for _ in range(int(10.0 / DT)):
        ref.set_snap(2.0)
        ref.propagate()
        speeds.append(ref.ref[1])
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds) >= -1e-12) and speeds.max() <= 2.0 + 1e-9
    t95 = (np.argmax(speeds >= 0.95 * 2.0) + 1) * DT
    assert 6.0 / OMEGA_R < t95 < 6.6 / OMEGA_R  # (p + w)^3 step: 6.30 / w
    # the position is the exact integral of the speed (ZOH of the snap)
    assert ref.ref[0] == pytest.approx(np.sum(speeds) * DT, rel=2e-3)


def test_governor_bounds():
    g, l = 9.81, 0.7
    a_lat = lateral_acceleration_bound(g, l)
    circle = Circle(1.2)
    jet = circle.jet(0.4).ravel().tolist()
    expect = min(math.sqrt(a_lat * 1.2), R_MAX * 1.2)
    assert governor(circle, 0.4, jet, 5.0, a_lat) == pytest.approx(expect, rel=1e-12)
    assert governor(circle, 0.4, jet, 1.0, a_lat) == 1.0
    line = Line((0, 0, 1), (5, 1, 1))
    assert governor(line, 0.5, line.jet(0.5).ravel().tolist(), 7.0, a_lat) == 7.0
    # vectorised twin for the results: the same numbers
    f8 = FigureEight()
    s = np.linspace(0.0, 6.0, 41)
    scalar = [governor(f8, x, f8.jet(x).ravel().tolist(), 2.5, a_lat) for x in s]
    assert np.allclose(governed_speeds(f8, s, 2.5, a_lat), scalar, rtol=1e-12, atol=0)


@pytest.mark.parametrize("path, s0", [(FigureEight(a=1.3), 0.7), (Helix(1.7, 0.6), 2.0)])
def test_yaw_feedforward_is_the_fourth_time_derivative(path, s0):
    """a4 = d^4 alpha(s(t))/dt^4 along sigma(t) with (sigma', .., sigma'''') = (ref[1..3], snap)."""
    ref = [0.0, 1.2, 0.3, -0.2]
    snap = 0.15
    a4 = yaw_feedforward(path.jet(s0).ravel().tolist(), None, ref, snap)

    def speed(u):
        return float(np.linalg.norm(path.jet(u)[1]))

    def alpha(tau):
        sig = ref[1] * tau + ref[2] * tau**2 / 2 + ref[3] * tau**3 / 6 + snap * tau**4 / 24
        s = brentq(lambda u: quad(speed, s0, u, epsabs=1e-14, epsrel=1e-14, limit=200)[0] - sig,
                   s0 - 1, s0 + 1, xtol=1e-15)
        j = path.jet(s)
        return math.atan2(j[1][1], j[1][0])

    h = 0.005
    vals = np.unwrap([alpha(k * h) for k in range(-3, 4)])
    fd = np.dot([-1 / 6, 2, -13 / 2, 28 / 3, -13 / 2, 2, -1 / 6], vals) / h**4
    assert a4 == pytest.approx(fd, rel=2e-3, abs=1e-6)


def test_yaw_feedforward_uses_the_yaw_reference_and_is_off_near_vertical():
    jet = Helix(1.0, 0.5).jet(0.3).ravel().tolist()
    ref = [0.0, 1.0, 0.0, 0.0]
    assert yaw_feedforward(jet, [0.0, 0.0, 0.0, 0.0, 2.0], ref, 0.0) == pytest.approx(2.0 / math.hypot(1.0, 0.5 / (2 * math.pi)) ** 4)
    vertical = Line((0, 0, 0), (0.01, 0, 5)).jet(0.3).ravel().tolist()
    assert yaw_feedforward(vertical, None, ref, 0.0) == 0.0


def test_b0_at_rest_on_the_path_is_the_nominal_b0():
    """At rest (ref speed and acceleration 0), mu = 1, on the path: the reference flight state is
    the paper's nominal state, so b0 equals nominal_b."""
    path = Helix(2.0, 0.8)
    jet = path.jet(1.1).ravel().tolist()
    yaw = math.atan2(jet[4], jet[3]) + 0.1
    g, l = 9.81, 0.7
    x16 = reference_state(jet[0:3], yaw, reference_thrust(jet, 0.0, 0.0, g), 1.0, g, l * g)
    b = np.asarray(generated_function("normal_form")(x16, 0.0, jet, (g, l))[2], dtype=float).ravel(order="F")
    b0 = scale_columns(b.tolist(), 1.0)
    nominal = np.asarray(generated_function("nominal_b")(yaw, jet, (g, l)), dtype=float).ravel(order="F")
    assert np.allclose(b0, nominal, rtol=1e-12, atol=1e-12)
    # mu scales the thrust and attitude columns, not the yaw column
    b2 = scale_columns(b.tolist(), 2.0)
    assert np.allclose(b2[4:8], b[4:8]) and np.allclose(b2[0:4], b[0:4] / 2) and np.allclose(b2[8:], b[8:] / 2)
    assert scale_columns([math.nan] + [1.0] * 15, 1.0) is None


def test_gate_rejects_outliers_and_accepts_a_persistent_jump():
    gate = Gate(speed=1.0, dt=DT)
    gate.good([0.0, 0.0, 1.0], 0.0)
    assert gate.check([0.001, 0.0, 1.0], 0.0) == ACCEPT
    assert gate.check([1000.0, 0.0, 1.0], 0.0) == REJECT
    gate.bad()
    assert gate.check([0.0, 0.0, 1.0], 0.0) == ACCEPT  # back: the outlier was one sample
    gate.good([0.0, 0.0, 1.0], 0.0)
    assert gate.check([0.0, 0.0, 1.0], 1.0) == REJECT  # yaw jump
    verdicts = []
    for _ in range(N_JUMP):
        verdicts.append(gate.check([0.5, 0.0, 1.0], 0.0))
        gate.bad()
    assert verdicts[:-1] == [REJECT] * (N_JUMP - 1) and verdicts[-1] == JUMP
    for _ in range(N_GAP):
        gate.bad()
    assert gate.gap


def test_clock_flags_frozen_backward_jumped_and_nonfinite():
    clock = Clock(DT)
    assert not clock.check(5.0, initialised=False)
    assert not clock.check(5.0 + DT, True)
    assert clock.check(5.0 + DT, True)  # frozen
    assert clock.check(4.0, True)  # back
    assert not clock.check(4.0 + DT, True)
    assert clock.check(5.0, True)  # jumped
    assert clock.check(math.nan, True)
    assert not clock.check(5.0 + DT, True)


def test_default_level_from_thrust_to_weight():
    assert default_level(crazyflie()) == pytest.approx(0.7)
    assert default_level(one_kg()) == pytest.approx(0.7)
    heavy = Vehicle(m=1.0, l_arm=0.1, J0=0.01, Jpsi=0.02, C_rho=1.0, Fmax=1.1 * 9.81 * 1.6 / 4)
    assert default_level(heavy) == pytest.approx(0.87 * 1.76 - 1, rel=1e-6)
    weak = Vehicle(m=1.0, l_arm=0.1, J0=0.01, Jpsi=0.02, C_rho=1.0, Fmax=1.2 * 9.81 / 4)
    with pytest.raises(ValueError, match="thrust/weight"):
        default_level(weak)
    unlimited = Vehicle(m=1.0, l_arm=0.1, J0=0.01, Jpsi=0.02, C_rho=1.0)
    assert default_level(unlimited) == 0.7


def _controller(path, speed=1.0):
    return ObserverController(path, one_kg(), default_gains(), speed, DT)


def test_nonfinite_state_is_reported_and_reset():
    path = Circle(1.5, center=(0.0, 0.0, 1.0))
    ctrl = _controller(path)
    P = path.jet(0.0)[0]
    F, status = ctrl.step(0.0, *P, math.pi / 2)
    assert status == 0
    ctrl.observer.z[2, 3] = math.nan
    F, status = ctrl.step(DT, *P, math.pi / 2)
    assert status == STATUS["STATE_RESET"] and not ctrl.initialised
    assert np.allclose(F, one_kg().hover_force())
    F, status = ctrl.step(2 * DT, *P, math.pi / 2)
    assert status == 0 and ctrl.initialised and np.all(np.isfinite(F))


def test_statuses_of_degraded_samples():
    path = Circle(1.5, center=(0.0, 0.0, 1.0))
    ctrl = _controller(path)
    P = np.asarray(path.jet(0.0)[0])
    yaw = math.pi / 2
    assert ctrl.step(0.0, *P, yaw)[1] == 0
    assert ctrl.step(DT, *P, yaw)[1] == 0
    assert ctrl.step(DT, *P, yaw)[1] == STATUS["TIMESTAMP_FAULT"]  # frozen clock: reported, flown
    assert ctrl.step(3 * DT, *(P + [1000.0, 0, 0]), yaw)[1] == STATUS["REJECTED"]
    assert ctrl.step(4 * DT, math.nan, 0, 0, yaw)[1] == STATUS["BAD_MEASUREMENT"]
    for k in range(5, 5 + N_GAP):
        ctrl.step(k * DT, math.nan, 0, 0, yaw)
    assert ctrl.step((5 + N_GAP) * DT, *P, yaw)[1] == STATUS["REACQUIRED"]
    assert ctrl.hold_left == ctrl.n_hold - 1
