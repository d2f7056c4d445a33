"""R15: the along-path channel's own gains (quadpath.control.along_path, beyond the paper).

The noise cost against an independent route (the gust study's 12-state loop of bench.gust_limit),
the per-vehicle rule, the scenario keys and their errors, and the behaviour it exists for: the
speed error under a random gust."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from quadpath.control.along_path import (
    GUST_A,
    GUST_GAMMA,
    ROTOR_NOISE_BUDGET,
    along_path_gains,
    rotor_noise,
    snap_noise,
)
from quadpath.control.tuning import Gains, default_gains, gamma_from_poles, observer_coefficients
from quadpath.flight.vehicle import crazyflie, one_kg
from quadpath.scenario import ScenarioError, parse_scenario, run_scenario
from quadpath.scenario.build import build_gains
from quadpath.scenario.library import resolve_scenario

from bench.gust_limit import loop, rms

LAW_A = observer_coefficients()
LAW_GAMMA = gamma_from_poles(lam=4.0)


@pytest.mark.parametrize(("a", "gamma", "k", "dt"), [(LAW_A, LAW_GAMMA, 30.0, 0.002), (GUST_A, GUST_GAMMA, 30.0, 0.002),
                                                     (GUST_A, GUST_GAMMA, 18.0, 0.004)])
def test_snap_noise_matches_the_gust_studys_loop(a, gamma, k, dt):
    """Two implementations of the sampled loop (this one: chain + observer + law; bench.gust_limit's
    with the drag and the gust states, both switched off) give the same RMS of v per unit noise."""
    want = rms(loop("observer", k=k, dt=dt, drag=0.0, sigma_a=0.0, noise=1.0, a=a, gamma=gamma))["u"]
    assert snap_noise(a, k, gamma, dt) == pytest.approx(want, rel=1e-6)  # two Lyapunov solves of 11 and 12 states


def test_snap_noise_of_an_unstable_loop_is_infinite():
    # poles of the feedback far beyond the observer's: the sampled loop diverges
    assert snap_noise(LAW_A, 2.0, gamma_from_poles(lam=400.0), 0.002) == np.inf


def test_rotor_noise_scales_with_the_vehicle_as_the_torque_over_the_hover_force():
    cf, kg = crazyflie(), one_kg()
    assert rotor_noise(cf, 100.0) == pytest.approx(100.0 * cf.J0 / (cf.l_arm * cf.m * 9.81**2), rel=1e-3)
    assert rotor_noise(kg, 1.0) / rotor_noise(cf, 1.0) == pytest.approx(
        (kg.J0 / (kg.l_arm * kg.m)) / (cf.J0 / (cf.l_arm * cf.m)))


def test_the_rule_gives_the_gust_design_where_the_rotors_afford_it():
    """At 0.5 mm the gust design costs 7.5 % of hover on the Crazyflie (taken) and 43 % on the 1 kg
    vehicle (refused: it keeps the law); a quieter declaration is judged at 0.5 mm; a noisier sensor
    keeps the law (the bandwidth rule slows every channel)."""
    cf, kg = crazyflie(), one_kg()
    a_s, gamma_s, cost = along_path_gains(cf, 5e-4, 1.0, 30.0, 0.002)
    assert a_s == GUST_A and gamma_s == pytest.approx(GUST_GAMMA) and cost == pytest.approx(0.0747, abs=5e-4)
    assert along_path_gains(cf, 0.0, 1.0, 30.0, 0.002)[2] == cost
    a_s, gamma_s, cost = along_path_gains(kg, 5e-4, 1.0, 30.0, 0.002)
    assert a_s is None and gamma_s is None and cost == pytest.approx(0.432, abs=2e-3) and cost > ROTOR_NOISE_BUDGET
    for vehicle in (cf, kg):  # a noisier sensor (r < 1) keeps the law's gains, affordable or not
        a_s, gamma_s, cost = along_path_gains(vehicle, 1e-3, 0.6, 18.0, 0.002)
        assert a_s is None and gamma_s is None and cost < ROTOR_NOISE_BUDGET


def _scenario(name: str, **controller):
    data = tomllib.loads(resolve_scenario(name).read_text())
    data.setdefault("controller", {}).update(controller)
    return parse_scenario(data, f"{name}.toml")


def test_build_gains_applies_the_rule_only_to_the_default_gains():
    sc = _scenario("circle")
    g = build_gains(sc.controller, sc.source, 5e-4, crazyflie())
    assert g.along_a == GUST_A and g.gamma == LAW_GAMMA and g.a == LAW_A
    assert build_gains(sc.controller, sc.source, 5e-4).along_a == LAW_A  # no vehicle: no rule
    assert build_gains(sc.controller, sc.source, 5e-4, one_kg()).along_a == LAW_A
    for key, value in (("k", 25.0), ("poles", 3.0), ("a", [5.0, 10.0, 10.0, 5.0, 1.0])):
        s = _scenario("circle", **{key: value})
        g = build_gains(s.controller, s.source, 5e-4, crazyflie())
        assert g.a_s is None and g.gamma_s is None, key  # the user's gains: every channel the same
    s = _scenario("circle", along_path_a=[6.0, 15.0, 20.0, 15.0, 6.0], along_path_gamma=[16.0, 32.0, 24.0, 8.0])
    g = build_gains(s.controller, s.source, 5e-4, crazyflie())
    assert g.along_a == (6.0, 15.0, 20.0, 15.0, 6.0) and g.along_gamma == (16.0, 32.0, 24.0, 8.0)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("along_path_a", [1.0, 1.0, 1.0, 1.0, 10.0], "controller.along_path_a: .*Hurwitz"),
    ("along_path_gamma", [1.0, 1.0, 1.0, 100.0], "controller.along_path_gamma: .*Hurwitz"),
    ("along_path_a", [1.0, 2.0], "controller.along_path_a"),
    ("along_path_gamma", [1.0, -2.0, 3.0, 4.0], "controller.along_path_gamma"),
])
def test_bad_along_path_gains_name_the_key(key, value, match):
    with pytest.raises(ScenarioError, match=match):
        s = _scenario("circle", **{key: value})
        build_gains(s.controller, s.source, 0.0, crazyflie())


def test_gains_validate_the_along_path_polynomials_by_name():
    with pytest.raises(ValueError, match="along_path_a: expected 5"):
        Gains(gamma=LAW_GAMMA, a=LAW_A, k=30.0, N=1e4, a_s=(1.0, 2.0))
    with pytest.raises(ValueError, match="along_path_gamma: .*Hurwitz"):
        Gains(gamma=LAW_GAMMA, a=LAW_A, k=30.0, N=1e4, gamma_s=(1.0, 1.0, 1.0, 100.0))
    g = default_gains()
    assert g.along_a == g.a and g.along_gamma == g.gamma


def _gust_flight(seed: int, law: bool, engine: str = "c"):
    data = tomllib.loads(resolve_scenario("circle").read_text())
    m = crazyflie().m
    data["simulation"]["engine"] = engine
    data["disturbances"] = {"noise_position": 5e-4, "noise_yaw": 5e-4, "seed": seed,
                            "wind": [{"type": "gust", "force": [0.34 * m * 0.3] * 3, "time_constant": 0.5,
                                      "seed": seed}]}
    if law:
        data["controller"] |= {"along_path_a": list(LAW_A), "along_path_gamma": list(LAW_GAMMA)}
    return run_scenario(parse_scenario(data, "circle-gust.toml"))


def test_the_gust_design_lowers_the_speed_error_under_a_random_gust():
    """The Monte Carlo's gust (0.3 m/s per axis through 0.34 N s/m per kg, 0.5 s) with 0.5 mm of noise
    on the circle at 1 m/s: the along-path channel's gust design (the Crazyflie's default) against
    the same flight with the law's polynomials given explicitly. Seeds not used in tuning; measured
    ratios 0.51..0.89 on seeds 1..8."""
    ratios = []
    for seed in (21, 22, 23, 24):
        gust, law = _gust_flight(seed, law=False), _gust_flight(seed, law=True)
        assert gust.summary["gains"]["along_path_a"] == list(GUST_A)
        assert law.summary["gains"]["along_path_a"] == list(LAW_A)
        assert not gust.summary["diverged"]
        e_gust, e_law = (f.summary["max_speed_error_after_transient"] for f in (gust, law))
        assert e_gust < e_law, seed
        ratios.append(e_gust / e_law)
    assert np.mean(ratios) < 0.85, ratios


def test_python_and_c_engines_fly_the_gust_design_alike():
    p, c = _gust_flight(21, law=False, engine="python"), _gust_flight(21, law=False, engine="c")
    for key in ("max_speed_error_after_transient", "max_dist_after_transient"):
        assert p.summary[key] == pytest.approx(c.summary[key], rel=1e-6, abs=1e-9)


def _mix_history(name: str, inertia: float = 0.0, noise: float = 0.0, faults=None, duration: float = 8.0):
    """(t, ap_mix, beta, status) at every step of a Python flight of ``name`` with the default gains."""
    import quadpath.control.observer_law as law

    data = tomllib.loads(resolve_scenario(name).read_text())
    data["simulation"] |= {"duration": duration}
    data["objective"] = {"transient": duration / 2}
    data["disturbances"] = {"inertia_mismatch": inertia, "noise_position": noise, "noise_yaw": noise}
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


def test_the_gust_design_is_scheduled_after_the_start_while_the_inertia_holds():
    """Nominal vehicle: the law's along-path control until AP_START (3 s), then the gust design within
    AP_RAMP (0.5 s). Inertia x2: beta finds 0.5 during the start, outside AP_BAND, and the channel keeps the
    law's gains (flown from the start with 0.1-0.5 mm of noise the gust design diverged there)."""
    flight, h = _mix_history("circle")
    t, mix = h[:, 0], h[:, 1]
    assert np.all(mix[t < 3.0 - 0.01] == 0.0)
    assert np.all(mix[t > 3.5 + 0.01] == 1.0)
    assert np.all(np.diff(mix) <= 0.002 / 0.5 + 1e-12)  # a ramp, not a switch
    assert flight.summary["gains"]["along_path_a"] == list(GUST_A)
    flight, h = _mix_history("circle", inertia=1.0, noise=1e-4)
    assert np.max(h[:, 1]) == 0.0 and abs(h[-1, 2] - 0.5) < 0.05
    assert not flight.summary["diverged"]


def test_every_degraded_mode_flies_the_law_and_the_gust_design_returns_after_the_rejoin():
    """A 1 s dropout at 5 s on the figure-eight at 0.5 mm: the gust design's share is 0 from the first bad
    sample, through the re-acquisition's hold and re-sync, and for AP_START after it; then it returns (the
    robust modes run on the law's observer, as without R15)."""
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
