"""The generated functions (generated/manifest.json) as plain Python callables over the compiled
host C (:mod:`quadpath.model_c`): the code the C controller runs, at about a microsecond of C per
call plus the copies of the arguments (the straight-line Python of the same graphs took 2 us for
``deviations`` up to 37 us for ``normal_form_q``). The controllers evaluate ``deviations``,
``nominal_b``, ``normal_form``, ``normal_form_b`` and ``normal_form_q`` through
:func:`fast_function`."""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from functools import cache

from quadpath.control.c_controller import _manifest
from quadpath.model_c import bind


@cache
def _specs() -> dict[str, dict]:
    """The manifest's entry of every generated function by name (C name, input and output shapes)."""
    return {f["name"]: f for f in _manifest()["functions"]}


def fast_function(name: str) -> Callable:
    """The generated function ``name`` (manifest name, e.g. "deviations", "nominal_b_yawref") on
    its own buffers (one per call of this function: a controller owns its evaluators).

    Inputs with one entry are passed as floats, the others as sequences of exactly their size
    (CasADi's column-major order; anything else raises ValueError naming them); every output is
    returned as a list in column-major order. Where the math is undefined the outputs are NaN or
    Inf, as in C.
    """
    spec = _specs().get(name)
    if spec is None:
        raise ValueError(f"name: no generated function {name!r} (run `make derive`)")
    ins = [(ctypes.c_double * math.prod(i["shape"]))() for i in spec["inputs"]]
    outs = [(ctypes.c_double * math.prod(o["shape"]))() for o in spec["outputs"]]
    fn, call = bind(spec["c_name"], [ctypes.addressof(a) for a in ins], [ctypes.addressof(a) for a in outs])
    # a Python function for this signature: one copy per argument, the C call, one copy per output
    args = ", ".join(f"a{k}" for k in range(len(ins)))
    expected = ", ".join(f"{i['name']} ({len(buf)})" for i, buf in zip(spec["inputs"], ins))
    lines = [f"def {name}({args}):", "    try:"]
    lines += [f"        i{k}[0] = a{k}" if len(buf) == 1 else f"        i{k}[:] = a{k}" for k, buf in enumerate(ins)]
    lines += ["    except (TypeError, ValueError):",
              f"        raise ValueError('{name}: expected the numbers {expected}') from None",
              "    if fn(arg, res, iw, w, mem):", f"        raise RuntimeError('the generated C {name} failed')",
              f"    return {', '.join(f'o{k}[:]' for k in range(len(outs)))},"]
    namespace = {"fn": fn, **dict(zip(("arg", "res", "iw", "w", "mem"), call)),
                 **{f"i{k}": buf for k, buf in enumerate(ins)}, **{f"o{k}": buf for k, buf in enumerate(outs)}}
    exec(compile("\n".join(lines), f"<generated {name}>", "exec"), namespace)  # noqa: S102 - our own code, from the manifest
    return namespace[name]
