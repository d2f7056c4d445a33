"""The generated host C of the model functions (generated/host/quadpath_model.c, double) through ctypes.

The library is the one :func:`quadpath.control.c_controller.build_library` compiles with the host
C compiler on first use and caches (the controller library links the generated model, so the
model's ``qp_*`` functions are exported there too). :func:`bind` prepares one generated function
on caller-owned buffers (a call is then the C call alone). :class:`NormalFormC` packs the inputs of
``qp_normal_form[_yawref]`` and ``qp_nominal_b[_yawref]`` into one preallocated buffer the two
functions share, so an evaluation is a copy of the inputs, two C calls and one copy of the
outputs (a few microseconds; the CasADi virtual machine takes ~20 us). No validation here: the
caller (:mod:`quadpath.normal_form`) checks the packed inputs and the outputs.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable, Sequence
from functools import cache

import numpy as np

_INT = ctypes.c_longlong  # casadi_int of the host variant

# Packed input: x (16), sigma (1), jet (18, eta row-major by derivative order), params (g, l), yaw_jet (5).
X, SIGMA, JET, PARAMS, YAW_JET, N_IN = 0, 16, 17, 35, 37, 42
# Packed output: xi (16), q (4), b (16, column-major), b0 (16, column-major).
XI, Q, B, B0, N_OUT = 0, 16, 20, 36, 52


@cache
def library() -> ctypes.CDLL:
    """The host library (double); compiled and cached on first use."""
    from quadpath.control.c_controller import build_library

    return ctypes.CDLL(str(build_library("double")))


def bind(name: str, args: Sequence[int], results: Sequence[int]) -> tuple[Callable, tuple]:
    """``(fn, call_args)`` for the generated C function ``name`` (e.g. "qp_normal_form_b") reading its
    inputs at the addresses ``args`` and writing its outputs at ``results``; ``fn(*call_args)``
    evaluates it (nonzero: failure) on its own work arrays, kept alive by ``call_args``."""
    lib = library()
    fn = getattr(lib, name)
    fn.restype = ctypes.c_int
    sizes = [_INT() for _ in range(4)]
    getattr(lib, f"{name}_work")(*map(ctypes.byref, sizes))
    sz_arg, sz_res, sz_iw, sz_w = (max(s.value, 1) for s in sizes)
    arg = (ctypes.c_void_p * max(sz_arg, len(args)))(*args)
    res = (ctypes.c_void_p * max(sz_res, len(results)))(*results)
    return fn, (arg, res, (_INT * sz_iw)(), (ctypes.c_double * sz_w)(), ctypes.c_int(0))


class NormalFormC:
    """``qp_normal_form`` + ``qp_nominal_b`` (``yawref``: the ``_yawref`` pair, Remark 2) on shared
    buffers: write ``inputs`` (layout above) under ``lock``, then ``evaluate()`` returns a copy of
    the packed outputs."""

    def __init__(self, yawref: bool) -> None:
        suffix = "_yawref" if yawref else ""
        self.inputs = np.zeros(N_IN)
        self._out = np.zeros(N_OUT)
        self.lock = threading.Lock()
        ptr = self.inputs.ctypes.data
        out = self._out.ctypes.data
        f8 = self.inputs.itemsize
        nf_in = [X, SIGMA, JET, PARAMS] + ([YAW_JET] if yawref else [])
        b0_in = [X + 6, JET, PARAMS] + ([YAW_JET] if yawref else [])  # nominal_b(yaw = x[6], jet, params)
        self._calls = [bind(f"qp_normal_form{suffix}", [ptr + f8 * i for i in nf_in],
                            [out + f8 * i for i in (XI, Q, B)]),
                       bind(f"qp_nominal_b{suffix}", [ptr + f8 * i for i in b0_in], [out + f8 * B0])]

    def evaluate(self) -> np.ndarray:
        """Run both functions on ``inputs``; returns the packed outputs (a new array)."""
        for fn, args in self._calls:
            if fn(*args):
                raise RuntimeError("the generated C normal form failed")
        return self._out.copy()


@cache
def normal_form_c(yawref: bool = False) -> NormalFormC:
    """The compiled normal form (tangent frame, or the yaw-reference frame with ``yawref``);
    compiles and caches the host library on first use."""
    return NormalFormC(yawref)
