"""Unit tests of the robust observer law's parts: the gain-ratio stability window, the reference
and governor, the path feed-forward (the flat reference state), b0 at the reference flight state, the gate and the
clock check, the default level l and the non-finite state reset."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from quadpath.control import ObserverController, default_gains
from quadpath.control.compiled import fast_function
from quadpath.control.feedforward import flat_state, path_feedforward
from quadpath.control.gating import ACCEPT, JUMP, N_GAP, N_JUMP, REJECT, Clock, Gate
from quadpath.control.input_gain import (
    RHO2_DOWN,
    RHO2_MIN,
    AttitudeGainEstimate,
    default_level,
    reference_state,
    reference_thrust,
    scale_columns,
)
from quadpath.control.margins import gain_ratio_window, spectral_radius
from quadpath.control.reference import (
    OMEGA_R,
    R_MAX,
    REJOIN_D0,
    REJOIN_D1,
    REJOIN_POLE,
    CrossTrackReference,
    Reference,
    as_heading_rate,
    curvature,
    governor,
    lateral_acceleration_bound,
    rejoin_factor,
    speed_limit,
)
from quadpath.derive.contract import STATUS, STATUS_NAMES
from quadpath.flight.vehicle import Vehicle, crazyflie, one_kg
from quadpath.normal_form import generated_function
from quadpath.paths import Circle, FigureEight, Helix, Line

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
    for r_max in (R_MAX, 2.5, 1.0):  # R_MAX: the lateral acceleration binds; 2.5, 1.0: the heading rate
        expect = min(math.sqrt(a_lat * 1.2), r_max * 1.2)
        assert governor(circle, 0.4, jet, 5.0, a_lat, r_max) == pytest.approx(expect, rel=1e-12)
    assert governor(circle, 0.4, jet, 1.0, a_lat, R_MAX) == 1.0
    line = Line((0, 0, 1), (5, 1, 1))
    assert governor(line, 0.5, line.jet(0.5).ravel().tolist(), 7.0, a_lat, R_MAX) == 7.0


def test_rejoin_factor_slows_the_reference_only_off_the_path():
    """R13: 1 within REJOIN_D0 (objective (5)'s tube is far inside), 0 beyond REJOIN_D1, a smooth
    monotone step between, from the distance |(e1, e2)| whatever its direction."""
    assert (REJOIN_D0, REJOIN_D1) == (0.1, 1.0)
    assert rejoin_factor(0.0, 0.0) == rejoin_factor(0.06, -0.08) == 1.0  # 0.1 m
    assert rejoin_factor(0.6, 0.8) == rejoin_factor(0.0, -2.0) == 0.0  # 1 m
    assert rejoin_factor(0.55, 0.0) == pytest.approx(0.5, abs=1e-15)  # the midpoint
    assert rejoin_factor(0.0, 0.55) == rejoin_factor(-0.55, 0.0)
    d = np.linspace(0.0, 1.0, 2001)
    f = np.array([rejoin_factor(v, 0.0) for v in d])
    assert np.all(np.diff(f) <= 0.0) and np.all((f >= 0.0) & (f <= 1.0))
    slope = np.diff(f) / np.diff(d)
    assert np.max(np.abs(slope)) <= 1.5 / (REJOIN_D1 - REJOIN_D0) + 1e-9  # smoothstep: 1.5 / width at the middle
    assert abs(slope[int(0.1 / 0.0005)]) < 1e-2 and abs(slope[int(1.0 / 0.0005) - 1]) < 1e-2  # no kink at either end


def test_cross_track_reference_decays_as_its_chain_from_where_it_is_taken_over():
    """R14: taken over bumplessly (the law's cross-track error is 0 at that sample), then the chain
    (p + REJOIN_POLE)^4 from the offset at rest: no overshoot, the continuous response to the
    sampling's O(dt), and the acceleration it asks for is (REJOIN_POLE / 4)^2 of the paper's poles -4."""
    assert REJOIN_POLE == 3.0
    dt = 0.002
    cr = CrossTrackReference(dt)
    assert cr.rc == [[0.0] * 4, [0.0] * 4] and cr.set_snaps() == [0.0, 0.0]
    Z = [[9.0, 9.0, 9.0, 9.0, 9.0], [0.1, 0.2, 0.3, 0.4, 9.0], [0.5, 0.6, 0.7, 0.8, 9.0], [9.0] * 5]
    cr.take_over([9.0, -0.5, 0.25, 9.0], Z)
    assert cr.rc == [[-0.5, 0.2, 0.3, 0.4], [0.25, 0.6, 0.7, 0.8]]
    cr.take_over([0.0, 0.5, 0.0, 0.0], [[0.0] * 5] * 4)  # 0.5 m off in e1, at rest
    n = round(4.0 / dt)
    r = np.empty((n + 1, 4))
    r[0] = cr.rc[0]
    for k in range(n):
        cr.set_snaps()
        cr.propagate()
        r[k + 1] = cr.rc[0]
    assert np.all(np.asarray(cr.rc[1]) == 0.0)  # the other channel stays on the path
    t = np.arange(n + 1) * dt
    lam = REJOIN_POLE
    u = lam * t
    exact = 0.5 * np.exp(-u) * (1 + u + u**2 / 2 + u**3 / 6)  # (p + lam)^4 from rest
    exact_acc = -0.5 * lam**2 * np.exp(-u) * (u**2 / 2 - u**3 / 6)
    assert np.all(np.diff(r[:, 0]) <= 0.0) and np.all(r[:, 0] > 0.0)  # monotone, no overshoot
    assert np.max(np.abs(r[:, 0] - exact)) < 2e-3 * 0.5
    assert np.max(np.abs(r[:, 2] - exact_acc)) < 2e-2 * np.max(np.abs(exact_acc))
    assert np.max(np.abs(exact_acc)) == pytest.approx(0.5 * lam**2 * 0.1306020, rel=1e-4)  # 0.59 m/s^2 (poles -4: 1.04)
    assert r[-1, 0] < 0.01  # within 1 cm after 4 s


def test_speed_cap_of_the_re_sync_is_the_governor_bound_at_the_point():
    """R13: after a jump the reference re-syncs at most at the speed the local curvature allows,
    min(sqrt(a_lat / kappa), r_max / kappa): on the figure-eight's 0.45 m lobe end at the default
    bounds about 1.8 m/s; none on a line."""
    path = FigureEight()
    lo, hi = path.s_range
    s = np.linspace(lo, hi, 400, endpoint=False)
    kap = [curvature(path.jet_flat(v)) for v in s]
    k_max = max(kap)
    a_lat = lateral_acceleration_bound(9.81, 0.7)
    cap = speed_limit(k_max, math.inf, a_lat, R_MAX)
    assert cap == min(math.sqrt(a_lat / k_max), R_MAX / k_max)
    assert 1.0 < cap < 2.5
    line = Line([0.0, 0.0, 1.0], [5.0, 0.0, 1.0])
    assert speed_limit(curvature(line.jet_flat(0.5)), math.inf, a_lat, R_MAX) == math.inf


def test_governed_target_does_not_alias_on_tight_turns():
    """On the figure-eight at 2.5 m/s every look-ahead window holds one of its 0.45 m turns, so the
    target stays at the heading-rate bound R_MAX x 0.45 m wherever the governor is evaluated: the
    curvature samples are dense enough not to step over the turn (8 samples let it jump between
    1.81 and 2.13 m/s, faster than the reference filter follows)."""
    path = FigureEight(2.0, 2.0, 0.5, center=(0, 0, 1.5))
    a_lat = lateral_acceleration_bound(9.81, 0.7)
    lo, hi = path.s_range
    v = np.array([governor(path, s, path.jet(s).ravel().tolist(), 2.5, a_lat, R_MAX)
                  for s in np.linspace(lo, hi, 1001)])
    assert v.min() == pytest.approx(R_MAX * 0.45, rel=0.02)
    assert v.max() < 1.03 * v.min()


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "fast"])
def test_heading_rate_bound_is_validated(bad):
    assert as_heading_rate(None) == R_MAX
    assert as_heading_rate(2.5) == 2.5
    with pytest.raises(ValueError, match="max_heading_rate"):
        as_heading_rate(bad)


def _mp_figure_eight(s, k):
    """d^k eta/ds^k of FigureEight(2, 2, 0.5, (0, 0, 1.5)) in mpmath."""
    sn = lambda w: w**k * mp.sin(w * s + k * mp.pi / 2)
    cs = lambda w: w**k * mp.cos(w * s + k * mp.pi / 2)
    return [2 * sn(1), sn(2), mp.mpf("0.5") * cs(1) + (mp.mpf("1.5") if k == 0 else 0)]


def _mp_yaw_reference(s, k):
    """d^k phi_ref/ds^k of phi_ref(s) = 0.4 + 0.3 sin(s)."""
    return (mp.mpf("0.4") if k == 0 else 0) + mp.mpf("0.3") * mp.sin(s + k * mp.pi / 2)


@pytest.mark.parametrize("yaw_reference", [False, True])
def test_flat_state_is_the_reference_flight(yaw_reference):
    """On the path with s(t) a polynomial and the yaw on its reference, the state and input found by
    differentiating position and yaw numerically at 40 digits (independent of flat_state's closed
    form) are flat_state's x_ref, the generated normal form gives xi = (sigma, sigma', sigma'',
    sigma''') x (1, 0, 0, 0) there and q + b u_ref = (sigma'''', 0, 0, 0) (eq. 12), so the
    feed-forward ff = (sigma'''', 0, 0, 0) - q(x_ref) is b(x_ref) u_ref."""
    G, L = 9.81, 0.7
    lg = L * G
    coef = [mp.mpf(c) for c in ("0.3", "0.37", "0.21", "-0.4", "0.9", "0.5")]  # s(t) = sum c_j t^j / j!

    def sd(t, k):
        return sum(coef[j] * t ** (j - k) / mp.factorial(j - k) for j in range(k, len(coef)))

    def yaw(t):
        if yaw_reference:
            return _mp_yaw_reference(sd(t, 0), 0)
        e1 = _mp_figure_eight(sd(t, 0), 1)
        return mp.atan2(e1[1], e1[0])

    def attitude_thrust(t):  # (theta, psi, ubar1) from P'' (eq. 8) and the yaw
        s, s1, s2 = sd(t, 0), sd(t, 1), sd(t, 2)
        e1, e2 = _mp_figure_eight(s, 1), _mp_figure_eight(s, 2)
        f = [e2[i] * s1**2 + e1[i] * s2 for i in range(3)]
        f[2] += G
        d = mp.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
        p = yaw(t)
        bx = (mp.cos(p) * f[0] + mp.sin(p) * f[1]) / d
        by = (mp.cos(p) * f[1] - mp.sin(p) * f[0]) / d
        return mp.atan2(bx, f[2] / d), -mp.asin(by), lg * mp.atanh((d - G) / lg)

    def D(fun, k):
        return float(mp.diff(fun, 0, k))

    with mp.workdps(40):
        pos = [lambda t, i=i: _mp_figure_eight(sd(t, 0), 0)[i] for i in range(3)]
        theta, psi, ub = ((lambda t, i=i: attitude_thrust(t)[i]) for i in range(3))
        speed = lambda t: mp.sqrt(sum(v * v for v in _mp_figure_eight(sd(t, 0), 1))) * sd(t, 1)
        x = ([D(p, 0) for p in pos] + [D(p, 1) for p in pos] + [D(yaw, 0), D(theta, 0), D(psi, 0)]
             + [D(yaw, 1), D(theta, 1), D(psi, 1), D(ub, 0), D(ub, 1), D(yaw, 2), D(yaw, 3)])
        u = [D(ub, 2), D(yaw, 4), D(theta, 2), D(psi, 2)]
        sig = [D(speed, k) for k in range(4)]
        jet = [float(v) for k in range(6) for v in _mp_figure_eight(coef[0], k)]
        yaw_jet = [float(_mp_yaw_reference(coef[0], k)) for k in range(5)] if yaw_reference else None
    x_ref = flat_state(jet, yaw_jet, [0.0, *sig[:3]], G, lg)
    assert np.allclose(x_ref, x, rtol=0, atol=1e-12)
    tail = (yaw_jet,) if yaw_reference else ()
    name = "normal_form_yawref" if yaw_reference else "normal_form"
    xi, q, b = (np.asarray(v, dtype=float) for v in generated_function(name)(x_ref, 1.25, jet, (G, L), *tail))
    expect = np.zeros((4, 4))
    expect[:, 0] = [1.25, *sig[:3]]
    assert np.allclose(xi.reshape(4, 4), expect, rtol=0, atol=1e-12)
    residual = q.ravel() + b @ u - [sig[3], 0.0, 0.0, 0.0]
    assert np.max(np.abs(residual)) <= 1e-12 * (1 + np.max(np.abs(q)))
    nf = fast_function(name.replace("normal_form", "normal_form_q"))
    ff = path_feedforward(nf, jet, yaw_jet, [0.0, *sig[:3]], sig[3], (G, L))
    assert np.allclose(ff, b @ u, rtol=0, atol=1e-11)


def test_path_feedforward_vanishes_where_the_path_needs_no_input_and_is_off_near_vertical():
    """On a circle at constant speed q(x_ref) = 0 (docs/paper-notes.md), so only the reference's
    snap is fed forward; near a vertical tangent without a yaw reference the heading is undefined
    and so is x_ref: (snap, 0, 0, 0)."""
    nf = fast_function("normal_form_q")
    jet = Circle(1.5).jet(0.7).ravel().tolist()
    ff = path_feedforward(nf, jet, None, [0.0, 2.0, 0.0, 0.0], 0.0, (9.81, 0.7))
    assert np.allclose(ff, 0.0, atol=1e-12)
    ff = path_feedforward(nf, jet, None, [0.0, 2.0, 0.3, 0.0], 0.1, (9.81, 0.7))
    assert np.max(np.abs(ff[1:])) > 1e-3  # accelerating along the circle needs more than the snap
    vertical = Line((0, 0, 0), (0.01, 0, 5)).jet(0.3).ravel().tolist()
    assert flat_state(vertical, None, [0.0, 1.0, 0.0, 0.0], 9.81, 0.7 * 9.81) is None
    assert path_feedforward(nf, vertical, None, [0.0, 1.0, 0.0, 0.0], 0.25, (9.81, 0.7)) == [0.25, 0.0, 0.0, 0.0]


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


def test_b0_falls_back_to_the_previous_step_when_both_evaluations_fail():
    """Step 7d: reference-state b not finite, then nominal_b not finite: b0 stays the previous
    step's (the C twin keeps c->b0), so the control is not dropped to zero."""
    path = Circle(1.5, center=(0.0, 0.0, 1.0))
    ctrl = _controller(path)
    P = path.jet(0.0)[0]
    for k in range(3):
        ctrl.step(k * DT, *P, math.pi / 2)
    before = list(ctrl.b0)
    assert any(v != 0.0 for v in before)
    nan16 = ([math.nan] * 16,)
    ctrl._normal_form_b = ctrl._nominal_b = lambda *args: nan16
    F, status = ctrl.step(3 * DT, *P, math.pi / 2)
    assert ctrl.b0 == before and status == 0 and np.all(np.isfinite(F))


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
    assert ctrl.hold_left == 0  # a gap shorter than the hold: re-initialised, no control hold
    k0 = 6 + N_GAP
    for k in range(k0, k0 + ctrl.n_hold):
        ctrl.step(k * DT, math.nan, 0, 0, yaw)
    assert ctrl.step((k0 + ctrl.n_hold) * DT, *P, yaw)[1] == STATUS["REACQUIRED"]
    assert ctrl.hold_left == ctrl.n_hold - 1  # a gap as long as the hold: the control holds too


def _noisy_regression(est: AttitudeGainEstimate, g: float, noise: float, steps: int, seed: int = 1) -> float:
    """Feed step 9b a plant whose attitude gain is ``g`` times the model's: the lumped estimate in input
    coordinates is ``r = (g G[U] - G[beta U]) / beta`` (so ``Y = g G[U]``) plus white noise (the
    observer's amplified measurement noise); ``U`` a sum of sines in the regression's band. Returns the
    last squared correlation."""
    rng = np.random.default_rng(seed)
    for n in range(steps):
        t = n * 0.002
        U = [0.0] + [math.sin(7.0 * t + j) + 0.5 * math.sin(11.0 * t + 2 * j) for j in range(3)]
        r = [0.0] + [(g * est.phi[4][j] - est.chi[4][j]) / est.beta + noise * rng.standard_normal() for j in range(3)]
        est.update(r, U)
    return est.sxy * est.sxy / (est.sxx * est.syy)


def test_inertia_estimate_low_pass_keeps_white_noise_out_of_the_regression():
    """Step 9b's low-pass after the washout: with white noise as large as the input on the lumped
    estimate (as the observer's z5 carries measurement noise) beta still finds the plant's gain 0.5; with
    the low-pass bypassed the squared correlation stays far below the gate (0.016) and beta stays at 1."""
    est = AttitudeGainEstimate(30.0, 0.002)
    _noisy_regression(est, 0.5, 1.0, 6000)
    assert abs(est.beta - 0.5) < 0.03, est.beta
    bypass = AttitudeGainEstimate(30.0, 0.002)
    bypass.al = 1.0
    rho2 = _noisy_regression(bypass, 0.5, 1.0, 6000)
    assert bypass.beta == 1.0 and rho2 < 0.5 * RHO2_DOWN, (bypass.beta, rho2)


@pytest.mark.parametrize("slope, moves", [(1.5, False), (0.5, True)])
def test_inertia_estimate_gate_is_stricter_for_a_move_up(slope, moves):
    """Noise and gusts bias the slope up, never down: a window whose squared correlation lies between
    RHO2_DOWN and RHO2_MIN moves beta down to its slope but not up."""
    est = AttitudeGainEstimate(30.0, 0.002)
    est.started = True
    rho2 = 0.5 * (RHO2_DOWN + RHO2_MIN)
    est.sxx, est.sxy = 1.0, slope
    est.syy = slope * slope / rho2  # the zero sample below scales the three sums alike
    est.update([0.0] * 4, [0.0] * 4)
    if moves:
        assert est.beta < 1.0
    else:
        assert est.beta == 1.0
