"""The flying vehicle: parameters and the one rotor mixing (eq. 4, Statement 2), the plant
(eqs. 4, 8), disturbances."""

from quadpath.flight.disturbances import MeasurementNoise, ParameterMismatch, Wind
from quadpath.flight.plant import Plant, hover_state
from quadpath.flight.vehicle import (
    G,
    Mixing,
    Vehicle,
    controls_to_forces,
    crazyflie,
    forces_to_controls,
    one_kg,
    preset,
)

__all__ = [
    "G", "MeasurementNoise", "Mixing", "ParameterMismatch", "Plant", "Vehicle", "Wind",
    "controls_to_forces", "crazyflie", "forces_to_controls", "hover_state", "one_kg", "preset",
]
