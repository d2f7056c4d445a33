"""quadpath.normal_form: shapes, batching, and clear errors on bad input."""

import subprocess
import sys

import numpy as np
import pytest
import quadpath
from curves import random_states


@pytest.fixture(scope="module")
def sample():
    x, s, jets = random_states("helix", 5, np.random.default_rng(3))
    return x, s, jets


def test_fields_and_shapes(sample):
    x, s, jets = sample
    r = quadpath.normal_form(x[0], s[0], 1.0, jets[0])
    assert r.xi.shape == (4, 4) and r.q.shape == (4,)
    assert r.b.shape == r.b0.shape == r.btilde.shape == (4, 4)
    assert r.xi[0, 0] == 1.0  # xi1 = (sigma, e1, e2, dphi)
    np.testing.assert_allclose(r.btilde, r.b - r.b0)


def test_batch_equals_single_calls(sample):
    x, s, jets = sample
    sigma = np.arange(len(s), dtype=float)
    batch = quadpath.normal_form_batch(x, s, sigma, jets)
    for i in range(len(s)):
        single = quadpath.normal_form(x[i], s[i], sigma[i], jets[i])
        for field in ("xi", "q", "b", "b0", "btilde"):
            np.testing.assert_allclose(getattr(batch, field)[i], getattr(single, field), rtol=1e-14, atol=1e-14)


def test_deviations_and_nominal_b_match_normal_form(sample):
    x, s, jets = sample
    r = quadpath.normal_form(x[1], s[1], 2.0, jets[1])
    np.testing.assert_allclose(quadpath.deviations(x[1, 0:3], x[1, 6], 2.0, jets[1]), r.xi[0])
    np.testing.assert_allclose(quadpath.nominal_b(x[1, 6], jets[1]), r.b0)


@pytest.mark.parametrize("change, argument", [
    (lambda a: a.update(x=np.zeros(15)), "x"),
    (lambda a: a.update(x=np.full(16, np.nan)), "x"),
    (lambda a: a.update(jet=np.zeros((5, 3))), "jet"),
    (lambda a: a.update(jet=np.full((6, 3), np.inf)), "jet"),
    (lambda a: a.update(sigma="abc"), "sigma"),
    (lambda a: a.update(s=np.nan), "s"),
    (lambda a: a.update(l=1.0), "l"),
    (lambda a: a.update(l=0.0), "l"),
    (lambda a: a.update(g=-9.81), "g"),
    (lambda a: a.update(yaw_jet=np.zeros(4)), "yaw_jet"),
])
def test_bad_input_raises_value_error_naming_the_argument(sample, change, argument):
    x, s, jets = sample
    arguments = {"x": x[0], "s": s[0], "sigma": 0.0, "jet": jets[0]}
    change(arguments)
    with pytest.raises(ValueError, match=rf"^{argument}:"):
        quadpath.normal_form(**arguments)


def test_geometry_errors(sample):
    _x, _s, _jets = sample
    vertical = np.zeros((6, 3))
    vertical[1] = (0, 0, 1)
    state = np.zeros(16)
    with pytest.raises(ValueError, match="vertical.*yaw_jet"):
        quadpath.normal_form(state, 0.0, 0.0, vertical)
    assert np.all(np.isfinite(quadpath.normal_form(state, 0.0, 0.0, vertical, yaw_jet=np.zeros(5)).b))
    circle = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    beyond_centre = np.zeros(16)
    beyond_centre[0] = -0.5  # 1.5 m inward of a unit circle: past the centre of curvature
    with pytest.raises(ValueError, match="tube"):
        quadpath.normal_form(beyond_centre, 0.0, 0.0, circle)


def test_import_derives_nothing():
    """``import quadpath`` loads the generated functions, never SymPy or the derivation (behaviour,
    not wall time: the import's speed follows from this)."""
    code = ("import sys; import quadpath, quadpath.control; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'sympy' or "
            "(m.startswith('quadpath.derive.') and m != 'quadpath.derive.contract')))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "[]", out  # the contract is plain data; nothing symbolic is loaded
