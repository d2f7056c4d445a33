"""The flying vehicle: parameters and rotor mixing, the plant (eqs. 4, 8), disturbances."""
