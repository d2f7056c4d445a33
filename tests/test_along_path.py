"""R16: the along-path channel's LQG (quadpath.control.along_path, beyond the paper).

The design against an independent route (the gust study's physical-coordinate LQG loop of
bench.gust_limit), its noise cost, the per-vehicle rule, the scenario key and its errors, and the
behaviour it exists for: the speed error under a random gust, without giving up the robust modes."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from quadpath.control.along_path import (
    AP_DRAG,
    AP_TAU,
    RHO,
    ROTOR_NOISE_BUDGET,
    AlongPathLQG,
    along_path_gains,
    continuous_model,
    design,
    model,
    rotor_noise,
    snap_noise,
)
from quadpath.control.tuning import Gains, default_gains
from quadpath.flight.vehicle import crazyflie, one_kg
from quadpath.scenario import ScenarioError, parse_scenario, run_scenario
from quadpath.scenario.build import build_gains
from quadpath.scenario.library import resolve_scenario
from scipy.linalg import expm

from bench.gust_limit import DRAG_PER_KG, GUST_TAU, _closed_kalman, _plant, loop, rms


def _physical():
    """The map T from the gust study's physical state (p1, p2, a, j, d) (y'' = a + d - c p2) to the
    chain coordinates (y, y', y'', y^(3), d) of the design."""
    c, tau = AP_DRAG, AP_TAU
    return np.array([[1, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, -c, 1, 0, 1],
                     [0, c * c, -c, 1, -1 / tau - c], [0, 0, 0, 0, 1]], dtype=float)


def test_the_model_is_the_gust_studys_plant_in_chain_coordinates():
    """The same physical model as bench.gust_limit._plant (drag, OU gust), through T: A = T Ac T^-1."""
    assert AP_TAU == GUST_TAU and AP_DRAG == DRAG_PER_KG
    T = _physical()
    Phi_p, Gam_p, _ = _plant(0.002, GUST_TAU, DRAG_PER_KG, 0.0)
    Phi, Gam = model(0.002)
    assert np.allclose(Phi, T @ Phi_p @ np.linalg.inv(T), rtol=1e-12, atol=1e-12)
    assert np.allclose(Gam, T @ Gam_p, rtol=1e-12, atol=1e-18)
    A, _B, _Qc = continuous_model()
    assert np.allclose(Phi, expm(A * 0.002), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("dt", [0.002, 0.004])
def test_the_design_flies_the_gust_studys_loop_with_the_same_noise_cost(dt):
    """The Kalman gain and the feedback mapped to physical coordinates and closed around bench's own
    plant: the noise's RMS of u there equals :func:`snap_noise` (chain plant, two Lyapunov solves), and
    at 500 Hz it is the noise cost of (p + 1)^5 at k = 50 (how RHO was chosen)."""
    kf, kc, _nu = design(dt)
    T = _physical()
    got = snap_noise(kf, kc, dt)
    assert np.isfinite(got) and got > 0
    if dt == 0.002:
        want = rms(loop("observer", k=50.0, dt=dt, drag=0.0, sigma_a=0.0, noise=1.0))["u"]
        assert got == pytest.approx(want, rel=1e-4)
    # independent route: bench's current-estimate Kalman loop with the design's gains in its coordinates
    Phi_d, Gam_d, _ = _plant(dt, GUST_TAU, DRAG_PER_KG, 0.0)
    Kf_p = np.linalg.solve(T, np.asarray(kf))
    Kc_p = np.asarray(kc) @ T
    lp = _closed_kalman(Phi_d, Gam_d, np.zeros((5, 5)), Kf_p, Kc_p, 1.0)
    assert rms(lp)["u"] == pytest.approx(snap_noise_with_drag(kf, kc, dt), rel=1e-6)


def snap_noise_with_drag(kf, kc, dt):
    """snap_noise's loop with the plant carrying the model's drag: the loop bench closes above."""
    from scipy.linalg import solve_discrete_lyapunov

    Phi, Gam = model(dt)
    kf, kc = np.asarray(kf), np.asarray(kc)
    n = 11
    F = np.zeros((n, n))
    Gn = np.zeros(n)
    F[:5, :5], F[:5, 10] = Phi, Gam
    IK = np.eye(5) - np.outer(kf, np.eye(5)[0])
    F[5:10, 5:10], F[5:10, 10] = IK @ Phi, IK @ Gam
    F[5:10] += np.outer(kf, F[0])
    Gn[5:10] = kf
    F[10], Gn[10] = -kc @ F[5:10], -kc @ Gn[5:10]
    P = solve_discrete_lyapunov(F, np.outer(Gn, Gn))
    return float(np.sqrt(P[10, 10]))


def test_the_lqg_beats_the_bound_free_observer_family_in_the_linear_loop():
    """Speed-error RMS under the campaign's gust and 0.5 mm of noise (bench's loop, physical
    coordinates): the LQG at k = 50's noise cost against (p + 1)^5 at k = 50 (the same cost)."""
    kf, kc, _nu = design(0.002)
    T = _physical()
    Phi_d, Gam_d, Qd = _plant(0.002, GUST_TAU, DRAG_PER_KG, DRAG_PER_KG * 0.3)
    lp = _closed_kalman(Phi_d, Gam_d, Qd, np.linalg.solve(T, np.asarray(kf)), np.asarray(kc) @ T, 5e-4)
    lqg = rms(lp)["speed"]
    law50 = rms(loop("observer", k=50.0))["speed"]
    assert lqg < 0.85 * law50, (lqg, law50)


def test_rho_sets_the_noise_cost_and_a_costlier_design_is_faster():
    assert snap_noise(*design(0.002, rho=RHO / 10.0)[:2], 0.002) > snap_noise(*design(0.002)[:2], 0.002)


def test_the_sampled_step_is_the_design_and_the_difference_form_is_exact():
    """AlongPathLQG: predict with (Phi, Gam), correct with kf; zeta/difference invert each other."""
    kf, kc, nu = design(0.002)
    assert nu == pytest.approx(5e-4**2 / (1.0 - kf[0]), rel=1e-9)  # S = R / (1 - K0) of the current-estimate form
    lqg = AlongPathLQG(kf, kc, 0.002)
    Phi, Gam = model(0.002)
    rng = np.random.default_rng(3)
    zeta, u, y = rng.normal(size=5), 0.7, 1e-3
    zp = Phi @ zeta + Gam * u
    want = zp + np.asarray(kf) * (y - zp[0])
    got, r = lqg.update(list(zeta), u, y)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15) and r == pytest.approx(y - zp[0], rel=1e-12)
    assert np.allclose(lqg.propagate(list(zeta), u), zp, rtol=1e-12, atol=1e-15)
    assert lqg.control(list(zeta)) == pytest.approx(-float(np.dot(kc, zeta)), rel=1e-12)
    z0 = list(rng.normal(size=5))
    e = lqg.difference(list(zeta), z0)
    assert lqg.zeta(z0, e) == pytest.approx(list(zeta), rel=1e-15)
    assert e[4] == zeta[4]  # the gust estimate is kept, not differenced


def test_snap_noise_of_an_unstable_loop_is_infinite():
    kf, kc, _nu = design(0.002)
    assert snap_noise(kf, [-v for v in kc], 0.002) == np.inf


def test_rotor_noise_scales_with_the_vehicle_as_the_torque_over_the_hover_force():
    cf, kg = crazyflie(), one_kg()
    assert rotor_noise(cf, 100.0) == pytest.approx(100.0 * cf.J0 / (cf.l_arm * cf.m * 9.81**2), rel=1e-3)
    assert rotor_noise(kg, 1.0) / rotor_noise(cf, 1.0) == pytest.approx(
        (kg.J0 / (kg.l_arm * kg.m)) / (cf.J0 / (cf.l_arm * cf.m)))


def test_the_rule_gives_the_lqg_where_the_rotors_afford_it():
    """At 0.5 mm the LQG costs 16.5 % of hover per rotor on the Crazyflie (taken) and 96 % on the 1 kg
    vehicle (refused: it keeps the law); a quieter declaration is judged at 0.5 mm; a noisier sensor
    keeps the law (the bandwidth rule slows every channel)."""
    cf, kg = crazyflie(), one_kg()
    kf, kc, nu, cost = along_path_gains(cf, 5e-4, 1.0, 0.002)
    assert (kf, kc, nu) == design(0.002) and cost == pytest.approx(0.166, abs=3e-3) and cost < ROTOR_NOISE_BUDGET
    assert along_path_gains(cf, 0.0, 1.0, 0.002)[3] == cost
    kf, kc, nu, cost = along_path_gains(kg, 5e-4, 1.0, 0.002)
    assert kf is None and kc is None and nu is None and cost == pytest.approx(0.96, abs=0.02)
    kf, kc, nu, cost = along_path_gains(cf, 1e-3, 0.6, 0.002)  # a noisier sensor (r < 1) keeps the law
    assert kf is None and kc is None and nu is None


def _scenario(name: str, **controller):
    data = tomllib.loads(resolve_scenario(name).read_text())
    data.setdefault("controller", {}).update(controller)
    return parse_scenario(data, f"{name}.toml")


def test_build_gains_applies_the_rule_only_to_the_default_gains():
    sc = _scenario("circle")
    assert build_gains(sc.controller, sc.source, 5e-4, crazyflie()).lqg
    assert not build_gains(sc.controller, sc.source, 5e-4).lqg  # no vehicle: no rule
    assert not build_gains(sc.controller, sc.source, 5e-4, one_kg()).lqg
    for key, value in (("k", 25.0), ("poles", 3.0), ("a", [5.0, 10.0, 10.0, 5.0, 1.0])):
        s = _scenario("circle", **{key: value})
        assert not build_gains(s.controller, s.source, 5e-4, crazyflie()).lqg, key  # the user's gains
    s = _scenario("circle", along_path="law")
    assert not build_gains(s.controller, s.source, 5e-4, crazyflie()).lqg
    s = _scenario("circle", along_path="lqg", k=25.0)
    g = build_gains(s.controller, s.source, 5e-4, one_kg())  # forced: whatever the gains and vehicle
    assert g.lqg and (g.kf_s, g.kc_s, g.nu_s) == design(1.0 / s.controller.rate) and g.k == 25.0
    g = build_gains(s.controller, s.source, 2e-3, crazyflie())  # its filter for the declared noise
    assert (g.kf_s, g.kc_s, g.nu_s) == design(1.0 / s.controller.rate, 2e-3)


def test_a_bad_along_path_choice_names_the_key():
    with pytest.raises(ScenarioError, match="controller.along_path.*auto.*law.*lqg"):
        _scenario("circle", along_path="gust")


def test_a_programmatic_along_path_choice_is_checked_by_name():
    from dataclasses import replace

    sc = _scenario("circle")
    with pytest.raises(ScenarioError, match="controller.along_path: expected 'auto', 'law' or 'lqg'"):
        build_gains(replace(sc.controller, along_path="LQG"), sc.source, 5e-4, crazyflie())


def test_gains_validate_the_lqg_by_name():
    g = default_gains()
    for bad in ("abc", [[1.0] * 5], {1: 2}, [1.0] * 4):
        with pytest.raises(ValueError, match="kf_s: expected 5 finite"):
            Gains(gamma=g.gamma, a=g.a, k=30.0, N=1e4, kf_s=bad, kc_s=(1.0,) * 5, nu_s=1e-7)
    for bad in ("x", [1.0], True, 0.0):
        with pytest.raises(ValueError, match="nu_s: expected a positive"):
            Gains(gamma=g.gamma, a=g.a, k=30.0, N=1e4, kf_s=(1.0,) * 5, kc_s=(1.0,) * 5, nu_s=bad)
    with pytest.raises(ValueError, match="kf_s, kc_s, nu_s: expected all three"):
        Gains(gamma=g.gamma, a=g.a, k=30.0, N=1e4, kf_s=(1.0,) * 5)
    with pytest.raises(ValueError, match="kc_s: expected 5 finite"):
        Gains(gamma=g.gamma, a=g.a, k=30.0, N=1e4, kf_s=(1.0,) * 5, kc_s=(1.0, np.nan, 1.0, 1.0, 1.0), nu_s=1e-7)
    with pytest.raises(ValueError, match="nu_s: expected a positive"):
        Gains(gamma=g.gamma, a=g.a, k=30.0, N=1e4, kf_s=(1.0,) * 5, kc_s=(1.0,) * 5, nu_s=-1.0)
    assert not g.lqg


def _gust_flight(seed: int, law: bool, engine: str = "c", name: str = "circle", mass: float = 0.0):
    data = tomllib.loads(resolve_scenario(name).read_text())
    m = crazyflie().m
    data["simulation"]["engine"] = engine
    data["disturbances"] = {"noise_position": 5e-4, "noise_yaw": 5e-4, "seed": seed, "mass_mismatch": mass,
                            "wind": [{"type": "gust", "force": [0.34 * m * 0.3] * 3, "time_constant": 0.5,
                                      "seed": seed}]}
    if law:
        data["controller"] = data.get("controller", {}) | {"along_path": "law"}
    return run_scenario(parse_scenario(data, f"{name}-gust.toml"))


@pytest.mark.parametrize(("name", "mass"), [("circle", 0.0), ("spline", -0.15), ("viviani", 0.12)])
def test_the_lqg_lowers_the_speed_error_under_a_random_gust(name, mass):
    """The Monte Carlo's gust (0.3 m/s per axis through 0.34 N s/m per kg, 0.5 s) with 0.5 mm of noise
    at 1 m/s: the along-path LQG (the Crazyflie's default) against the same flight with
    ``along_path = "law"``, also with the mass off the model. Seeds not used in tuning."""
    ratios = []
    for seed in (31, 32, 33):
        lqg, law = _gust_flight(seed, False, name=name, mass=mass), _gust_flight(seed, True, name=name, mass=mass)
        assert lqg.summary["gains"]["along_path"] == "lqg" and law.summary["gains"]["along_path"] == "law"
        assert not lqg.summary["diverged"]
        e_lqg, e_law = (f.summary["max_speed_error_after_transient"] for f in (lqg, law))
        ratios.append(e_lqg / e_law)
    assert max(ratios) < 1.0 and np.mean(ratios) < 0.8, ratios


def test_python_and_c_engines_fly_the_lqg_alike():
    p, c = _gust_flight(21, law=False, engine="python"), _gust_flight(21, law=False, engine="c")
    for key in ("max_speed_error_after_transient", "max_dist_after_transient"):
        assert p.summary[key] == pytest.approx(c.summary[key], rel=1e-6, abs=1e-9)


def _mix_history(name: str, inertia: float = 0.0, noise: float = 0.0, faults=None, duration: float = 8.0,
                 declared: float | None = None):
    """(t, ap_mix, beta, status) at every step of a Python flight of ``name`` with the default gains."""
    import quadpath.control.observer_law as law

    data = tomllib.loads(resolve_scenario(name).read_text())
    data["simulation"] |= {"duration": duration}
    data["objective"] = {"transient": duration / 2}
    data["disturbances"] = {"inertia_mismatch": inertia, "noise_position": noise, "noise_yaw": noise}
    if declared is not None:
        data.setdefault("controller", {})["sensor_noise"] = declared
    if faults:
        data["faults"] = faults
    log = []
    original = law.ObserverController.step

    def step(self, t, *m):
        out = original(self, t, *m)
        log.append((t, self.ap_mix, self.inertia.beta, out[1]))
        return out

    law.ObserverController.step = step
    try:
        flight = run_scenario(parse_scenario(data, f"{name}.toml"))
    finally:
        law.ObserverController.step = original
    return flight, np.array(log)


def test_the_lqg_is_scheduled_after_the_start_while_the_inertia_holds():
    """Nominal vehicle: the law's along-path control until AP_START (3 s), then the LQG within AP_RAMP
    (0.5 s). Inertia x2: beta finds 0.5 during the start, outside AP_BAND, and the channel keeps the
    law alone."""
    flight, h = _mix_history("circle")
    t, mix = h[:, 0], h[:, 1]
    assert np.all(mix[t < 3.0 - 0.01] == 0.0)
    assert np.all(mix[t > 3.5 + 0.01] == 1.0)
    assert np.all(np.diff(mix) <= 0.002 / 0.5 + 1e-12)  # a ramp, not a switch
    assert flight.summary["gains"]["along_path"] == "lqg"
    flight, h = _mix_history("circle", inertia=1.0, noise=1e-4)
    assert np.max(h[:, 1]) == 0.0 and abs(h[-1, 2] - 0.5) < 0.05
    assert not flight.summary["diverged"]


def test_every_degraded_mode_flies_the_law_and_the_lqg_returns_after_the_rejoin():
    """A 1 s dropout at 5 s on the figure-eight at 0.5 mm: the LQG's share is 0 from the first bad
    sample, through the re-acquisition's hold and re-sync, and for AP_START after it; then it returns (the
    robust modes run on the law's observer)."""
    flight, h = _mix_history("figure-eight", noise=5e-4, duration=14.0,
                             faults=[{"type": "dropout", "time": 5.0, "duration": 1.0}])
    t, mix, status = h[:, 0], h[:, 1], h[:, 3]
    assert np.all(mix[(t > 3.6) & (t < 4.99)] == 1.0)
    bad = t[status == 1]
    assert bad.size and np.all(mix[status != 0] == 0.0)
    back = t[status == 5][0]  # re-acquired
    assert np.all(mix[(t >= bad[0]) & (t < back + 2.99)] == 0.0)
    assert np.all(mix[t > back + 3.6] == 1.0)
    assert not flight.summary["diverged"] and flight.summary["degraded"]["reacquired"] == 1
    c = flight.timeseries
    assert np.max(c["dist"][c["t"] >= 11.0]) < 0.02  # the matrix's criterion: back within 2 cm 5 s after the gap


def test_a_sensor_noisier_than_declared_leaves_the_channel_to_the_law(monkeypatch):
    """Declared 0.5 mm (the LQG is chosen), flown with 2 mm on the circle: the LQG's mean-square
    innovation is 16 times its design's, beyond AP_NU, so its share stays 0 and the flight is the law's
    (measured 2.4 mm off the path). Without the monitor the LQG's noise holds the Crazyflie's rotors at a
    limit 14 % of the time: 6.6 cm off the path, the speed 21 cm/s off."""
    import quadpath.control.observer_law as law

    flight, h = _mix_history("circle", noise=2e-3, declared=5e-4, duration=10.0)
    assert flight.summary["gains"]["along_path"] == "lqg"
    assert np.max(h[:, 1]) == 0.0 and not flight.summary["diverged"]
    assert flight.summary["max_dist_after_transient"] < 0.01
    monkeypatch.setattr(law, "AP_NU", 1e9)
    monkeypatch.setattr(law, "AP_NU_ON", 1e9)
    blind, h = _mix_history("circle", noise=2e-3, declared=5e-4, duration=10.0)
    assert np.max(h[:, 1]) == 1.0
    assert blind.summary["max_dist_after_transient"] > 5.0 * flight.summary["max_dist_after_transient"]
    assert blind.summary["rotor_saturation_fraction"] > 0.05


def test_the_lqg_waits_for_its_model_to_fit_after_a_rejoin(monkeypatch):
    """Found by the fault sweep: the surface at 3 m/s, the vehicle teleported 0.3 m inward at 8 s. After
    the rejoin the law's along-path speed still swings by 0.15 m/s at 3 s, where the LQG's estimate lags
    (its model knows small gust accelerations); its share ramped in there kicked the vehicle (3.2 cm at
    the matrix's check against the law's 0.7). Its share now rises only while its mean-square innovation
    is within AP_NU_ON (1.25) times the design's: back within 0.1 cm."""
    import quadpath.control.observer_law as law

    import bench.robust as br

    name, speed, t_fault = "surface", 3.0, 8.0
    longest = max(br.SWEEP_TIMES) + 3.0 + br.BACK_AFTER + br.STAY
    path = br._long_enough(name, speed, longest)
    entry = {"type": "teleport", "time": t_fault, "offset": [0.0, 0.0, 0.0]}
    calm = br.fly(name, "python", speed=speed, duration=longest, path=path)
    entry["offset"] = [float(v) for v in 0.3 * br._normals(calm, [t_fault])[t_fault]]
    duration = br.fault_end(entry) + br.BACK_AFTER + br.STAY
    flight = br.fly(name, "python", speed=speed, duration=duration, path=path, faults=[entry])
    assert flight.summary["gains"]["along_path"] == "lqg"
    worst, _F = br.recovery(flight, entry)
    assert worst <= 0.005
    monkeypatch.setattr(law, "AP_NU_ON", law.AP_NU)  # rising wherever the monitor allows the LQG at all
    eager = br.fly(name, "python", speed=speed, duration=duration, path=path, faults=[entry])
    assert br.recovery(eager, entry)[0] > br.BACK_WITHIN


def test_tight_fast_turns_keep_the_law_and_their_yaw():
    """The LQG's attitude jitter couples into the yaw at high heading rates: the figure-eight (radius of
    curvature 0.45 m) at 1.8 m/s with 0.5 mm of noise flew 2.4 degrees of yaw error with it, 0.45 with the
    law. The rule refuses it above TURN_RATE_MAX (3.5 rad/s) of heading rate; at 1.5 m/s (3.3 rad/s) it
    keeps it and the yaw within 1 degree."""
    from quadpath.control.along_path import TURN_RATE_MAX, turn_rate
    from quadpath.scenario.build import build_path

    assert along_path_gains(crazyflie(), 5e-4, 1.0, 0.002, TURN_RATE_MAX + 0.1)[0] is None
    assert along_path_gains(crazyflie(), 5e-4, 1.0, 0.002, TURN_RATE_MAX)[0] is not None
    sc = _scenario("figure-eight")
    path = build_path(sc.path, sc.source)
    assert turn_rate(path, 1.0, 4.0) == pytest.approx(1.0 / 0.45, rel=0.02)
    assert turn_rate(path, 3.0, 4.0) == 4.0  # the governor's bound
    for speed, want in ((1.5, "lqg"), (1.8, "law")):
        data = tomllib.loads(resolve_scenario("figure-eight").read_text())
        data["reference"]["speed"] = speed
        data["simulation"]["engine"] = "c"
        data["disturbances"] = {"noise_position": 5e-4, "noise_yaw": 5e-4, "seed": 41}
        s = run_scenario(parse_scenario(data, "figure-eight.toml")).summary
        assert s["gains"]["along_path"] == want, speed
        assert s["max_yaw_error_after_transient_deg"] < 1.0 and s["objective_5_met"], speed
