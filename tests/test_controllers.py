"""Controller building blocks and the observer-based step of docs/architecture.md."""

from __future__ import annotations

import math

import numpy as np
import pytest
import quadpath
from quadpath.control import (
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
    STATUS_REJECTED,
    ObserverController,
    StateFeedbackController,
)
from quadpath.control.compiled import fast_function
from quadpath.control.feedforward import flat_state
from quadpath.control.linalg import lu_solve4
from quadpath.control.observer import discretize_foh, open_loop_matrices
from quadpath.control.reference import R_MAX, governor
from quadpath.control.tuning import default_gains
from quadpath.flight.plant import Plant
from quadpath.flight.vehicle import controls_to_forces, crazyflie, one_kg
from quadpath.normal_form import deviations as nf_deviations
from quadpath.normal_form import generated_function
from quadpath.paths import Circle, FigureEight, Helix
from quadpath.paths.frames import wrap_angle
from quadpath.paths.projection import arc_increment, global_search, newton
from quadpath.simulate import initial_state

G = 9.81


# --------------------------------------------------------------------------- generated functions
@pytest.mark.parametrize("name", ["deviations", "nominal_b", "normal_form", "deviations_yawref",
                                  "nominal_b_yawref", "normal_form_yawref"])
def test_fast_functions_equal_the_casadi_functions(name):
    f = generated_function(name)
    fast = fast_function(name)
    rng = np.random.default_rng(5)
    for _ in range(20):
        args = []
        for i in range(f.n_in()):
            n = f.nnz_in(i)
            v = rng.normal(size=n) * 0.3
            if f.name_in(i) == "params":
                v = np.array([G, 0.5])
            if f.name_in(i) == "jet":
                v[3:6] += [1.0, 0.5, 0.2]  # a regular tangent
            args.append(float(v[0]) if n == 1 else v.tolist())
        expected = f(*args)
        expected = expected if isinstance(expected, tuple) else (expected,)
        got = fast(*args)
        for e, g in zip(expected, got):
            e = np.array(e).ravel(order="F")
            assert np.allclose(g, e, rtol=1e-14, atol=1e-14 * (1 + np.max(np.abs(e))))


def test_fast_function_refuses_an_unknown_name_and_a_wrong_argument_size():
    with pytest.raises(ValueError, match="^name: no generated function 'nope'"):
        fast_function("nope")
    deviations = fast_function("deviations")
    with pytest.raises(ValueError, match=r"^deviations: expected the numbers P \(3\), yaw \(1\)"):
        deviations([0.0, 0.0], 0.0, 0.0, [0.0] * 18)
    with pytest.raises(ValueError, match="^deviations: expected"):
        deviations([0.0, 0.0, 0.0], "yaw", 0.0, [0.0] * 18)



# --------------------------------------------------------------------------- small helpers
def test_wrap_angle_is_in_half_open_interval():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    for a in np.random.default_rng(0).uniform(-50, 50, 1000):
        w = wrap_angle(float(a))
        assert -math.pi < w <= math.pi
        assert abs(math.remainder(a - w, 2 * math.pi)) < 1e-12


def test_lu_solve4_with_pivoting_and_singular():
    rng = np.random.default_rng(3)
    for _ in range(200):
        B = rng.normal(size=(4, 4))
        w = rng.normal(size=4)
        x = lu_solve4(B.ravel(order="F").tolist(), w.tolist())
        assert np.allclose(B @ x, w, atol=1e-10 * np.linalg.cond(B))
    B = np.array([[0.0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 2], [0, 0, 3, 0]])  # needs pivoting
    assert np.allclose(lu_solve4(B.ravel(order="F").tolist(), [1, 2, 3, 4]), np.linalg.solve(B, [1, 2, 3, 4]))
    S = np.ones((4, 4))
    assert lu_solve4(S.ravel(order="F").tolist(), [1, 2, 3, 4]) is None


def test_projection_helpers_on_a_circle_and_a_helix():
    c = Circle(2.0, (0.0, 0.0, 1.0))
    P = [2.5 * math.cos(1.0), 2.5 * math.sin(1.0), 1.3]
    s = newton(c, P, 0.9)
    assert s == pytest.approx(1.0, abs=1e-12)
    assert newton(c, [0.0, 0.0, 1.0], 0.5) is None  # the centre: g' = 0, outside the tube
    assert global_search(c, P) == pytest.approx(1.0, abs=1e-12)
    # across the seam: s is not wrapped, Newton continues past 2 pi
    P2 = [2.2 * math.cos(0.05), 2.2 * math.sin(0.05), 1.0]
    assert newton(c, P2, 2 * math.pi - 0.05) == pytest.approx(2 * math.pi + 0.05, abs=1e-12)
    h = Helix(1.0, 0.5, turns=4.0)
    P3 = h.jet(3 * 2 * math.pi + 0.4)[0] + np.array([0.05, 0.0, 0.0])
    s3 = global_search(h, P3.tolist())
    s_brute, d_brute = h_proj(h, P3)
    assert abs(s3 - s_brute) < 1e-3  # the right turn of the helix
    assert np.linalg.norm(h.jet(s3)[0] - P3) <= d_brute + 1e-12
    assert arc_increment(c, 0.3, 0.7) == pytest.approx(2.0 * 0.4, rel=1e-14)
    assert arc_increment(c, 0.7, 0.3) == pytest.approx(-2.0 * 0.4, rel=1e-14)


def h_proj(path, P):
    s = np.linspace(*path.s_range, 200001)
    d = np.linalg.norm(path.jet(s)[:, 0, :] - P, axis=1)
    return s[np.argmin(d)], float(np.min(d))


# --------------------------------------------------------------------------- reference step
class ReferenceStep:
    """The robust observer step of docs/architecture.md written again for a flight without faults
    (every sample good, no re-acquisition), with numpy and the CasADi functions behind
    quadpath.normal_form: a deliberate twin of quadpath.control.observer_law. It shares with the
    product only the path, the governor and the flat reference state of the path feed-forward
    (each checked on its own in tests/test_robust_law.py against a vectorised twin and numerical
    derivatives)."""

    W, TAU, L = 1.5, 1.0, 0.7

    def __init__(self, path, vehicle, gains, V, dt):
        self.path, self.vehicle, self.gains, self.V, self.dt = path, vehicle, gains, V, dt
        self.Ad, self.By0, self.By1, self.Bu = discretize_foh(gains.a, gains.k, dt)
        self.n_vel, self.n_sync = round(1.5 / (gains.k * dt)), round(3.0 / (gains.k * dt))
        self.a_lat = 0.6 * G * math.sqrt((1 + self.L) ** 2 - 1)
        self.init = False

    def project(self, P, s):
        for _ in range(20):
            J = self.path.jet(s)
            r = P - J[0]
            g, gp = r @ J[1], r @ J[2] - J[1] @ J[1]
            assert gp < 0
            ds = -g / gp
            s += ds
            if abs(ds) < 1e-12 * (1 + abs(s)):
                return s
        raise AssertionError("no convergence")

    def arc(self, a, b):
        x, w = np.polynomial.legendre.leggauss(4)
        u = 0.5 * (a + b) + 0.5 * (b - a) * x
        return 0.5 * (b - a) * np.sum(w * np.linalg.norm(self.path.jet(u)[:, 1, :], axis=1))

    def b0(self, P, yaw, jet, mu):
        """b at the reference flight state (attitude and thrust for the path's acceleration at the
        reference speed), thrust and attitude columns over mu."""
        d1, d2 = jet[1], jet[2]
        sp = np.linalg.norm(d1)
        acc = self.ref[2] * d1 / sp + self.ref[1] ** 2 * (d2 - (d1 @ d2) / sp**2 * d1) / sp**2
        f = acc + [0.0, 0.0, G]
        body = np.array([[math.cos(yaw), math.sin(yaw), 0], [-math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]) @ f
        body /= np.linalg.norm(f)
        psi, theta = -math.asin(np.clip(body[1], -1, 1)), math.atan2(body[0], body[2])
        lg = self.L * G
        ub = lg * math.atanh(np.clip((mu * np.linalg.norm(f) - G) / lg, -math.sqrt(0.5), math.sqrt(0.5)))
        x16 = [*P, 0, 0, 0, yaw, theta, psi, 0, 0, 0, ub, 0, 0, 0]
        b = quadpath.normal_form(x16, 0.0, 0.0, jet, g=G, l=self.L).b
        return b * np.array([1 / mu, 1.0, 1 / mu, 1 / mu])

    def step(self, t, P, yaw):
        P = np.asarray(P, dtype=float)
        if not self.init:
            s_grid = np.linspace(*self.path.s_range, 512, endpoint=not self.path.closed)
            s0 = s_grid[np.argmin(np.sum((self.path.jet(s_grid)[:, 0] - P) ** 2, axis=1))]
            self.s_prev = self.project(P, s0)
            self.ref, self.d_f, self.k, self.v_t, self.gov_hold = np.zeros(4), G, 0, self.V, 0
        s = self.project(P, self.s_prev)
        sigma = 0.0 if not self.init else self.sigma + self.arc(self.s_prev, s)
        jet = self.path.jet(s)
        xi1 = nf_deviations(P, yaw, sigma, jet)
        y = np.array([xi1[0] - self.ref[0], xi1[1], xi1[2], (xi1[3] + math.pi) % (2 * math.pi) - math.pi])
        if not self.init:
            self.z = np.zeros((4, 5))
            self.z[:, 0] = y
            self.ext = np.zeros(4)
            self.y_start = y[0]
            self.rc = np.zeros((2, 4))  # R14: the cross-track references start at the offset, at rest
            self.rc[:, 0] = y[1:3]
            self.init = True
        else:  # first-order hold on y from the previous sample, previous known input held
            self.z = (self.z @ self.Ad.T + np.outer(self.y_prev, self.By0)
                      + np.outer(y, self.By1) + np.outer(self.bu_prev, self.Bu))
            if self.k == self.n_vel:  # the along-path rate from the mean rate since the first sample
                self.z[0] = [y[0], (y[0] - self.y_start) / (self.n_vel * self.dt), 0.0, 0.0, 0.0]
            if self.k == self.n_vel + self.n_sync:  # the reference restarts at the estimated state
                y[0] -= self.z[0, 0]
                self.ref[:2] += self.z[0, :2]
                self.z[0, :2] = 0.0
                self.z[0, 2:4] += self.ref[2:4]
                self.ref[2:4] = 0.0
        self.sigma = sigma
        lg = self.L * G
        d1, d2 = jet[1], jet[2]
        sp = np.linalg.norm(d1)
        acc = self.ref[2] * d1 / sp + self.ref[1] ** 2 * (d2 - (d1 @ d2) / sp**2 * d1) / sp**2
        dn = np.linalg.norm(acc + [0.0, 0.0, G])  # the reference flight's specific thrust
        self.d_f += self.dt / self.TAU * ((lg * math.tanh(self.ext[0] / lg) + G) * G / dn - self.d_f)
        mu = min(max(self.d_f / G, 0.5), 2.0)
        if self.k % 10 == 0:  # a lowered target is held 5 s (250 evaluations at 500 Hz) before it rises
            v = governor(self.path, s, jet.ravel().tolist(), self.V, self.a_lat, R_MAX)
            if v <= self.v_t:
                self.v_t, self.gov_hold = v, round(5.0 / (10 * self.dt))
            elif self.gov_hold > 0:
                self.gov_hold -= 1
            else:
                self.v_t = v
        self.k += 1
        W = self.W
        d = math.hypot(y[1], y[2])  # R13: towards rest off the path (smoothstep from 0.1 m to 1 m)
        x = min(max((d - 0.1) / 0.9, 0.0), 1.0)
        snap = W**3 * (self.v_t * (1 - x * x * (3 - 2 * x)) - self.ref[1]) - 3 * W**2 * self.ref[2] - 3 * W * self.ref[3]
        b0 = self.b0(P, yaw, jet, mu)
        x_ref = flat_state(jet.ravel().tolist(), None, self.ref.tolist(), G, lg)
        ff = np.array([snap, 0.0, 0.0, 0.0]) - quadpath.normal_form(x_ref, s, 0.0, jet, g=G, l=self.L).q
        g1, g2, g3, g4 = self.gains.gamma
        z = self.z
        w = -z[:, 4] - g1 * y - g2 * z[:, 1] - g3 * z[:, 2] - g4 * z[:, 3]
        # R14: e1, e2 against references that decay as (p + 3)^4 (their snap fed forward)
        c_r = np.poly([-3.0] * 4)[:0:-1]  # (c1, c2, c3, c4) of p^4 + c4 p^3 + c3 p^2 + c2 p + c1
        snap_r = -(self.rc @ c_r)
        err = np.column_stack([y[1:3], z[1:3, 1:4]]) - self.rc
        w[1:3] = -z[1:3, 4] + snap_r - err @ np.array([g1, g2, g3, g4])
        if self.k <= self.n_vel + self.n_sync:  # the start: no along-path feedback
            w[0] = 0.0
        w = w + ff
        N = np.array(self.gains.N)
        U = N * np.tanh(np.linalg.solve(b0, w) / N)
        u = [lg * math.tanh(self.ext[0] / lg), self.ext[2], U[2], U[3]]
        F = np.clip(controls_to_forces(self.vehicle, u, G), 0.0, self.vehicle.Fmax)
        self.y_prev, self.bu_prev = y, b0 @ U - ff
        dt = self.dt
        self.ext = self.ext + [self.ext[1] * dt + U[0] * dt**2 / 2, U[0] * dt,
                               self.ext[3] * dt + U[1] * dt**2 / 2, U[1] * dt]
        r = self.ref
        self.ref = r + [r[1] * dt + r[2] * dt**2 / 2 + r[3] * dt**3 / 6 + snap * dt**4 / 24,
                        r[2] * dt + r[3] * dt**2 / 2 + snap * dt**3 / 6, r[3] * dt + snap * dt**2 / 2, snap * dt]
        taylor = np.array([[1, dt, dt**2 / 2, dt**3 / 6], [0, 1, dt, dt**2 / 2], [0, 0, 1, dt], [0, 0, 0, 1]])
        self.rc = self.rc @ taylor.T + np.outer(snap_r, [dt**4 / 24, dt**3 / 6, dt**2 / 2, dt])
        self.s_prev = s
        return F


def test_observer_step_matches_an_independent_reference_over_a_flight():
    path = FigureEight(2.0, 2.0, 0.5, (0.0, 0.0, 1.5))
    vehicle = crazyflie()
    gains = default_gains()
    dt = 0.002
    # steps 1-10 without the inertia estimate (step 9b has its own twin: tests/test_c_controller.py)
    ctrl = ObserverController(path, vehicle, gains, 1.0, dt, inertia_estimate=False)
    ref = ReferenceStep(path, vehicle, gains, 1.0, dt)
    plant = Plant(vehicle)
    x = initial_state(path, 0.4, 0.3)
    worst = 0.0
    for k in range(750):  # 1.5 s of flight, through the transient
        t = k * dt
        F, status = ctrl.step(t, x[0], x[1], x[2], wrap_angle(x[6]))
        assert status == STATUS_OK
        F_ref = ref.step(t, x[0:3], wrap_angle(x[6]))
        worst = max(worst, float(np.max(np.abs(np.array(F) - F_ref)) / np.max(np.abs(F_ref))))
        x = plant.steps(t, x, F, dt / 2, 2)
    assert worst < 1e-9, worst


# --------------------------------------------------------------------------- status handling
def _circle_controller(**kwargs):
    path = Circle(1.5, (0.0, 0.0, 1.0))
    return path, ObserverController(path, crazyflie(), default_gains(), 1.0, 0.002, **kwargs)


def test_first_sample_initialises_from_a_global_search():
    _, c = _circle_controller()
    P = [1.8 * math.cos(2.0), 1.8 * math.sin(2.0), 1.1]
    F, status = c.step(0.5, *P, 2.0 + math.pi / 2)
    assert status == STATUS_OK and c.initialised
    assert c.s_prev == pytest.approx(2.0, abs=1e-12)
    assert c.sigma_acc == 0.0
    assert c.ext_sample == [0.0] * 4
    # z was set to (xi~1, 0, 0, 0, 0) (the reference starts at rest with the vehicle), not propagated yet
    z = c.observer.z
    assert np.array_equal(z[:, 0], c.xi1)
    assert np.all(z[:, 1:] == 0.0)
    assert c.xi1[1] == pytest.approx(-0.3, abs=1e-12) and c.xi1[2] == pytest.approx(0.1, abs=1e-12)
    assert all(0.0 <= f <= crazyflie().Fmax for f in F)


def test_invalid_samples_before_and_after_initialisation():
    _, c = _circle_controller(pos_limit=100.0)
    hover = crazyflie().hover_force()
    F, status = c.step(0.0, math.nan, 0.0, 1.0, 0.0)
    assert status == STATUS_NOT_INITIALISED and F == pytest.approx((hover,) * 4)
    F, status = c.step(0.0, 500.0, 0.0, 1.0, 0.0)  # beyond pos_limit
    assert status == STATUS_NOT_INITIALISED and not c.initialised
    # valid samples on the path
    for k in range(10):
        t = 0.002 * k
        F, status = c.step(t, 1.5 * math.cos(0.1), 1.5 * math.sin(0.1), 1.0, 0.1 + math.pi / 2)
        assert status == STATUS_OK
    s_prev, sigma_prev = c.s_prev, c.sigma_acc
    z_before = c.observer.z.copy()
    bu_before = list(c._bu_prev)  # b0 U minus the reference and yaw feed-forwards
    F, status = c.step(0.02, math.inf, 0.0, 1.0, 0.0)
    assert status == STATUS_BAD_MEASUREMENT
    # zero innovation: the chain of integrators driven by the previous known input; the estimate
    # stands in for the measurement
    T, cvec = open_loop_matrices(0.002)
    bu = np.array(bu_before)
    expected = z_before @ T.T + np.outer(bu, cvec)
    assert np.allclose(c.observer.z, expected, rtol=1e-12, atol=1e-12)
    assert c.xi1 == c.observer.z[:, 0].tolist()
    # dead reckoning: s follows the estimated arc length (circle: |eta'| = R)
    assert abs(c.sigma_acc - sigma_prev) < 1e-3
    assert c.s_prev - s_prev == pytest.approx((c.sigma_acc - sigma_prev) / 1.5, rel=1e-9, abs=1e-15)
    assert all(0.0 <= f <= crazyflie().Fmax for f in F)
    # a sample far from the last accepted one is rejected by the gate
    F, status = c.step(0.022, 0.0, 0.0, 1.0, 0.0)
    assert status == STATUS_REJECTED
    assert all(0.0 <= f <= crazyflie().Fmax for f in F)
    # recovery
    F, status = c.step(0.024, 1.5 * math.cos(0.1), 1.5 * math.sin(0.1), 1.0, 0.1 + math.pi / 2)
    assert status == STATUS_OK


def test_projection_failure_inside_the_gate():
    """The centre of a small circle is within the gate's reach but has no regular closest point."""
    path = Circle(0.1, (0.0, 0.0, 1.0))
    c = ObserverController(path, crazyflie(), default_gains(), 0.2, 0.002)
    for k in range(5):
        F, status = c.step(0.002 * k, 0.1, 0.0, 1.0, math.pi / 2)
        assert status == STATUS_OK
    F, status = c.step(0.01, 0.0, 0.0, 1.0, math.pi / 2)
    assert status == STATUS_PROJECTION_FAILED
    assert all(0.0 <= f <= crazyflie().Fmax for f in F)


def test_controllers_reject_bad_arguments():
    path = Circle(1.5)
    v = crazyflie()
    gains = default_gains()
    with pytest.raises(ValueError, match="dt"):
        ObserverController(path, v, gains, 1.0, 0.0)
    with pytest.raises(ValueError, match="speed"):
        ObserverController(path, v, gains, math.nan, 0.002)
    for bad in ("fast", None, [1.0]):  # not a number: still named, not a bare float() error
        with pytest.raises(ValueError, match="^speed: expected a finite number"):
            ObserverController(path, v, gains, bad, 0.002)
    with pytest.raises(ValueError, match="^l: expected a finite number"):
        StateFeedbackController(path, v, gains, 1.0, l="half")
    with pytest.raises(ValueError, match="gains"):
        ObserverController(path, v, (1, 2, 3, 4), 1.0, 0.002)
    with pytest.raises(ValueError, match="vehicle"):
        ObserverController(path, "crazyflie", gains, 1.0, 0.002)
    with pytest.raises(ValueError, match="l"):
        ObserverController(path, v, gains, 1.0, 0.002, l=1.5)
    with pytest.raises(ValueError, match="gains"):
        StateFeedbackController(path, v, (1.0, -2.0, 3.0, 4.0), 1.0)
    with pytest.raises(ValueError, match="dt"):
        StateFeedbackController(path, v, gains, 1.0).step(0.0, initial_state(path))


def test_state_feedback_cancels_q_exactly():
    """Eq. 21: b U + q = -(g1 xi~1 + ... + g4 xi~4) at an arbitrary state near the path."""
    path = FigureEight(2.0, 2.0, 0.5, (0.0, 0.0, 1.5))
    c = StateFeedbackController(path, one_kg(), default_gains(), 1.0, 0.002)
    rng = np.random.default_rng(1)
    x16 = np.array(initial_state(path, 0.2, -0.1, s=0.7) + [0.0] * 4)
    x16[3:16] += rng.normal(size=13) * 0.1
    c.start(0.0, x16[0:3])
    s = c.s_prev
    U = np.array(c.control(0.3, x16, s, 0.4))
    xi, _, b = c.deviations(0.3, x16, s, 0.4)
    nf = quadpath.normal_form(x16, s, 0.4, path.jet(s))
    assert np.allclose(np.array(b).reshape(4, 4, order="F"), nf.b, rtol=1e-13)
    lhs = nf.q + nf.b @ U
    g1, g2, g3, g4 = default_gains().gamma
    xi = np.array(xi)
    assert np.allclose(lhs, -(g1 * xi[0] + g2 * xi[1] + g3 * xi[2] + g4 * xi[3]), rtol=1e-10, atol=1e-10)
    assert xi[0, 0] == pytest.approx(nf.xi[0, 0] - 1.0 * 0.3)
    assert xi[1, 0] == pytest.approx(nf.xi[1, 0] - 1.0)
