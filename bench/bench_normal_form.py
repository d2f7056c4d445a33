"""``quadpath.normal_form`` speed: one validated call over the compiled host C (target <= 10 us),
beside the two generated C functions alone and the CasADi functions alone.

    python -m bench.bench_normal_form            # median of 7 runs of 20000 calls

Wall time per call depends on the machine's load (other processes on the 2 cores); the CPU time
of the process (``time.process_time``) less so; the load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import time
import timeit

import numpy as np
import quadpath
from quadpath import model_c
from quadpath.paths import Helix

nf = importlib.import_module("quadpath.normal_form")


def _per_call_us(fn, number: int, repeat: int) -> tuple[float, float]:
    """Median wall and CPU (``time.process_time``) microseconds per call over ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        cpu0 = time.process_time()
        walls.append(timeit.Timer(fn).timeit(number))
        cpus.append(time.process_time() - cpu0)
    return statistics.median(walls) / number * 1e6, statistics.median(cpus) / number * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--number", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    path = Helix(1.5, 0.5, 4.0, (0.0, 0.0, 1.0))
    jet = path.jet(0.7)
    x = np.zeros(16)
    x[0:3] = jet[0] + [0.03, -0.02, 0.01]
    x[3:6] = [0.2, 0.9, 0.1]
    x[6], x[7], x[8], x[12] = 1.9, 0.04, -0.03, 0.1
    quadpath.normal_form(x, 0.7, 1.0, jet)  # compile / load once
    model = model_c.normal_form_c(False)
    casadi_nf, casadi_b0 = nf.generated_function("normal_form"), nf.generated_function("nominal_b")
    flat, params = jet.reshape(-1), [9.81, 0.5]
    rows = [
        ("quadpath.normal_form, one validated call", lambda: quadpath.normal_form(x, 0.7, 1.0, jet)),
        ("the two compiled C functions (qp_normal_form + qp_nominal_b) through ctypes", model.evaluate),
        ("the two CasADi functions, no validation", lambda: (casadi_nf(x, 1.0, flat, params),
                                                            casadi_b0(x[6], flat, params))),
    ]
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} (2 cores); median of {args.repeat} x {args.number} calls")
    for label, fn in rows:
        wall, cpu = _per_call_us(fn, args.number, args.repeat)
        print(f"{wall:8.2f} us wall {cpu:8.2f} us CPU  {label}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
