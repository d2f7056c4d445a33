"""The generated normal form against CasADi automatic differentiation of the same model (derive/ad_reference.py)."""

import numpy as np
import pytest
from curves import CURVES, random_states
from quadpath import normal_form_batch
from quadpath.derive import ad_reference

G, L = 9.81, 0.5
TOLERANCE = 1e-10


def _ad_outputs(functions, x, sigma, jets, yaw_jets=None):
    n = x.shape[0]
    args = [x.T, sigma[None, :], jets.reshape(n, 18).T, np.tile([[G], [L]], (1, n))]
    if yaw_jets is not None:
        args.append(yaw_jets.T)
    xi, q, b = functions["normal_form_ad"].map(n)(*args)
    b0 = functions["nominal_b_ad"].map(n)(*args)
    return (np.array(xi).T.reshape(n, 4, 4), np.array(q).T,
            np.array(b).reshape(4, n, 4).transpose(1, 0, 2), np.array(b0).reshape(4, n, 4).transpose(1, 0, 2))


def _scaled_error(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(1.0, np.max(np.abs(b), axis=tuple(range(1, b.ndim)), keepdims=True))
    return float(np.max(np.abs(a - b) / scale))


@pytest.mark.parametrize("yaw_reference", [False, True])
def test_generated_normal_form_matches_automatic_differentiation(yaw_reference):
    rng = np.random.default_rng(20261212)
    reference = ad_reference.build(yaw_reference)
    total = 0
    for name in CURVES:
        x, s, jets = random_states(name, 300, rng)
        sigma = rng.uniform(-5, 5, size=len(s))
        yaw_jets = rng.normal(size=(len(s), 5)) if yaw_reference else None
        ours = normal_form_batch(x, s, sigma, jets, g=G, l=L, yaw_jet=yaw_jets)
        xi, q, b, b0 = _ad_outputs(reference, x, sigma, jets, yaw_jets)
        for label, mine, theirs in (("xi", ours.xi, xi), ("q", ours.q, q), ("b", ours.b, b), ("b0", ours.b0, b0)):
            error = _scaled_error(mine, theirs)
            assert error <= TOLERANCE, f"{name}: {label} differs from AD by {error:.2e}"
        assert np.allclose(ours.btilde, ours.b - ours.b0, rtol=0, atol=0)
        total += len(s)
    assert total >= 1000


def test_det_b_closed_form_on_random_states():
    """det b = -sech^2(ubar1/(l g)) d^2 cos(psi) / (1 - (P - eta).eta'' / |eta'|^2)  (README, "Where b is singular")."""
    rng = np.random.default_rng(7)
    for name in CURVES:
        x, s, jets = random_states(name, 100, rng)
        r = normal_form_batch(x, s, np.zeros(len(s)), jets, g=G, l=L)
        d = L * G * np.tanh(x[:, 12] / (L * G)) + G
        sech_sq = 1 / np.cosh(x[:, 12] / (L * G)) ** 2
        rel = x[:, 0:3] - jets[:, 0]
        tube = 1 - np.sum(rel * jets[:, 2], axis=1) / np.sum(jets[:, 1] ** 2, axis=1)
        expected = -sech_sq * d**2 * np.cos(x[:, 8]) / tube
        np.testing.assert_allclose(np.linalg.det(r.b), expected, rtol=1e-11)
        np.testing.assert_allclose(np.linalg.det(r.b0), -(G**2), rtol=1e-12)
