"""Adapters that fly quadpath's controllers on simulators written elsewhere.

Each adapter lives in its own module and imports its simulator lazily, so
``import quadpath`` never needs the optional extras:

- :mod:`quadpath.adapters.rotorpy` - RotorPy 3.0.0 (``pip install quadpath[rotorpy]``):
  :class:`~quadpath.adapters.rotorpy.QuadpathController` runs the observer-based
  controller behind RotorPy's ``update(t, state, flat_output)`` interface.
"""
