"""RotorPy's parameter dicts: the optional import, the Crazyflie parameters, the inertia matrix
and the paper's vehicle model (eq. 4) of a parameter dict."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

_INSTALL_HINT = "RotorPy is an optional extra: pip install 'quadpath[rotorpy]' (rotorpy==3.0.0)"


def _import_rotorpy() -> Any:
    try:
        import rotorpy  # noqa: F401  (absolute import: the package, not this module)
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(_INSTALL_HINT) from exc
    return Multirotor


def crazyflie_params() -> dict:
    """A deep copy of RotorPy's Crazyflie parameter dict (rotorpy.vehicles.crazyflie_params)."""
    _import_rotorpy()
    from rotorpy.vehicles.crazyflie_params import quad_params

    return copy.deepcopy(quad_params)


def inertia_matrix(quad_params: Mapping) -> np.ndarray:
    """The inertia matrix of a RotorPy parameter dict (kg m^2)."""
    try:
        return np.array(
            [
                [quad_params["Ixx"], quad_params["Ixy"], quad_params["Ixz"]],
                [quad_params["Ixy"], quad_params["Iyy"], quad_params["Iyz"]],
                [quad_params["Ixz"], quad_params["Iyz"], quad_params["Izz"]],
            ],
            dtype=float,
        )
    except KeyError as exc:
        raise ValueError(f"quad_params: missing field {exc.args[0]!r}") from None


def rotorpy_vehicle(quad_params: Mapping) -> Any:
    """The paper's vehicle model (eq. 4) of a RotorPy parameter dict, without rotor limits.

    Only the force <-> virtual-control round trip (Statement 2 and eq. 4) uses it here, which is
    exact for any positive parameters; ``Fmax = None`` so that quadpath does not clip forces
    with the paper's mixing (RotorPy clips rotor speeds with its own allocation instead).
    """
    from quadpath.flight.vehicle import Vehicle

    try:
        arm = float(abs(np.asarray(quad_params["rotor_pos"]["r1"], dtype=float)[0]))
        c_rho = quad_params["k_m"] / quad_params["k_eta"] / quad_params["Izz"]
        return Vehicle(m=quad_params["mass"], l_arm=arm, J0=quad_params["Iyy"],
                       Jpsi=quad_params["Ixx"], C_rho=c_rho, Fmax=None, name="rotorpy")
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"quad_params: expected a RotorPy parameter dict ({exc})") from None
