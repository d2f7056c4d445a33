"""The Python API refuses what it cannot evaluate: ValueError naming the argument, never a silent
NaN, a CasADi error or a truncated complex number."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import quadpath

LEVEL = np.array([[0, 0, 1], [1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]], dtype=float)
"""Jet of the line eta(s) = (s, 0, 1): tangent along x."""


def _with_tangent(tangent) -> np.ndarray:
    jet = LEVEL.copy()
    jet[1] = tangent
    return jet


@pytest.mark.parametrize("tangent", [(0, 0, 0), (0, 0, 1)], ids=["zero", "vertical"])
def test_deviations_and_nominal_b_refuse_an_undefined_heading(tangent):
    jet = _with_tangent(tangent)
    with pytest.raises(ValueError, match=r"^jet: "):
        quadpath.deviations((0, 0, 1), 0.0, 0.0, jet)
    with pytest.raises(ValueError, match=r"^jet: "):
        quadpath.nominal_b(0.0, jet)


def test_vertical_tangent_with_a_yaw_reference_is_fine():
    jet = _with_tangent((0, 0, 1))
    assert np.all(np.isfinite(quadpath.deviations((0.1, 0, 1), 0.0, 0.0, jet, yaw_jet=np.zeros(5))))
    assert np.all(np.isfinite(quadpath.nominal_b(0.0, jet, yaw_jet=np.zeros(5))))


def test_degenerate_yaw_reference_is_refused():
    """Tangent along x and phi_ref = -pi/2: h = (-sin phi_ref, cos phi_ref, 0) = (1, 0, 0) is the
    tangent itself, so Remark 2's n1 is undefined."""
    yaw_jet = np.array([-math.pi / 2, 0, 0, 0, 0])
    for call in (lambda: quadpath.deviations((0, 0.1, 1), 0.0, 0.0, LEVEL, yaw_jet=yaw_jet),
                 lambda: quadpath.nominal_b(0.0, LEVEL, yaw_jet=yaw_jet),
                 lambda: quadpath.normal_form(np.r_[0, 0, 1, np.zeros(13)], 0.0, 0.0, LEVEL,
                                              yaw_jet=yaw_jet)):
        with pytest.raises(ValueError, match=r"^yaw_jet: "):
            call()
    ok = np.array([0.0, 0, 0, 0, 0])  # along the heading: fine
    assert np.all(np.isfinite(quadpath.deviations((0, 0.1, 1), 0.0, 0.0, LEVEL, yaw_jet=ok)))


def test_empty_batch_is_refused():
    with pytest.raises(ValueError, match=r"^x: .*empty"):
        quadpath.normal_form_batch(np.zeros((0, 16)), np.zeros(0), np.zeros(0), np.zeros((0, 6, 3)))


def test_complex_input_is_refused_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"^position: .*complex"):
            quadpath.deviations(np.array([0, 0, 1 + 1j]), 0.0, 0.0, LEVEL)
        with pytest.raises(ValueError, match=r"^yaw: .*complex"):
            quadpath.nominal_b(1j, LEVEL)
        with pytest.raises(ValueError, match=r"^x: .*complex"):
            quadpath.normal_form_batch(np.zeros((1, 16), dtype=complex), [0.0], [0.0], LEVEL[None])
