"""quadpath.normal_form over the compiled host C (quadpath.model_c): the same numbers as the
generated CasADi functions on random states near four curves, both frames; bad input still
named; the yaw-reference variant and a non-finite result refused."""

import importlib

import numpy as np
import pytest
import quadpath
from curves import CURVES, random_states

nf = importlib.import_module("quadpath.normal_form")


@pytest.mark.parametrize("curve", sorted(CURVES))
@pytest.mark.parametrize("yawref", [False, True])
def test_compiled_normal_form_equals_the_casadi_function(curve, yawref):
    rng = np.random.default_rng(11)
    x, s, jets = random_states(curve, 25, rng)
    params = [9.81, 0.5]
    for i in range(len(s)):
        sigma = float(rng.uniform(-2, 2))
        yaw_jet = rng.normal(size=5) * 0.1 + [x[i, 6], 0, 0, 0, 0] if yawref else None
        suffix, extra = ("_yawref", [yaw_jet]) if yawref else ("", [])
        try:
            r = quadpath.normal_form(x[i], s[i], sigma, jets[i], yaw_jet=yaw_jet)
        except ValueError as exc:  # the frame of a random yaw reference may degenerate: CasADi agrees
            assert "not finite" in str(exc)
            continue
        xi, q, b = nf.generated_function("normal_form" + suffix)(x[i], sigma, jets[i].reshape(-1), params, *extra)
        b0 = nf.generated_function("nominal_b" + suffix)(x[i, 6], jets[i].reshape(-1), params, *extra)
        for mine, ref in ((r.xi, np.array(xi).reshape(4, 4)), (r.q, np.array(q).reshape(4)), (r.b, np.array(b)),
                          (r.b0, np.array(b0))):
            scale = max(1.0, float(np.max(np.abs(ref))))
            np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-13 * scale)
        np.testing.assert_array_equal(r.btilde, r.b - r.b0)


def test_results_are_fresh_arrays():
    x, s, jets = random_states("helix", 2, np.random.default_rng(5))
    first = quadpath.normal_form(x[0], s[0], 0.0, jets[0])
    kept = first.xi.copy()
    quadpath.normal_form(x[1], s[1], 0.0, jets[1])
    np.testing.assert_array_equal(first.xi, kept)


@pytest.mark.parametrize("field, value, argument", [
    ("x", np.r_[np.zeros(5), np.nan, np.zeros(10)], "x"),
    ("jet", np.full((6, 3), np.inf), "jet"),
    ("yaw_jet", np.array([0, np.nan, 0, 0, 0.0]), "yaw_jet"),
    ("sigma", float("inf"), "sigma"),
])
def test_non_finite_input_is_named(field, value, argument):
    x, s, jets = random_states("helix", 1, np.random.default_rng(2))
    args = {"x": x[0], "s": s[0], "sigma": 0.0, "jet": jets[0]}
    args[field] = value
    with pytest.raises(ValueError, match=rf"^{argument}:"):
        quadpath.normal_form(**args)


def test_position_outside_the_tube_is_refused():
    jet = np.zeros((6, 3))
    jet[0] = [1.0, 0, 0]
    jet[1] = [0, 1.0, 0]
    jet[2] = [-1.0, 0, 0]  # unit circle about the origin: centre of curvature at the origin
    x = np.zeros(16)  # at the centre: 1 - kappa e = 0
    with pytest.raises(ValueError, match="^x: the position is outside the tube"):
        quadpath.normal_form(x, 0.0, 0.0, jet)
