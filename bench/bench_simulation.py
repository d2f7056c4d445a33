"""Closed-loop simulation speed: a 20 s flight of the observer-based
controller at 500 Hz (plant RK4 at 1 ms) in Python, target <= 1 s wall (>= 20x real time).

    python -m bench.bench_simulation            # default: 5 repetitions
    python -m bench.bench_simulation --repeat 9 --path helix
    python -m bench.bench_simulation --controller c   # the C controller in the same Python loop

``--controller c`` flies :class:`quadpath.control.c_controller.CController` (the generated C law,
with the C jets of the curve the C engine uses, :func:`quadpath.flight.engine.jets.c_jet_path`)
in the same Python plant loop (``simulate(..., engine="python")``): what the loop and the plant
cost around a C law.

Prints the wall time of each run (the whole ``simulate`` call: controller and plant loop plus
the post-processing of the recorded states), the median, the real-time factor, the loop alone,
and the microseconds per controller sample. A first short run (loading the compiled generated
functions, building the C library on first use) is not counted. Wall time depends on the machine's
load (other processes on the 2 cores): the CPU time of the process is printed too.
"""

from __future__ import annotations

import argparse
import statistics
import time

from quadpath.control import ObserverController
from quadpath.control.c_controller import CController
from quadpath.control.tuning import default_gains
from quadpath.flight.engine.jets import c_jet_path
from quadpath.flight.vehicle import crazyflie
from quadpath.paths import Circle, FigureEight, Helix
from quadpath.simulate import initial_state, simulate

PATHS = {
    "figure-eight": lambda: (FigureEight(2.0, 2.0, 0.5, (0.0, 0.0, 1.5)), 0.45),
    "helix": lambda: (Helix(1.5, 1.5, 3.0, (0.0, 0.0, 1.0)), 1.0),
    "circle": lambda: (Circle(1.5, (0.0, 0.0, 1.0)), 1.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=500.0, help="controller rate, Hz")
    ap.add_argument("--path", choices=sorted(PATHS), default="figure-eight")
    ap.add_argument("--controller", choices=("python", "c"), default="python",
                    help="the observer-based law in Python (ObserverController) or in C (CController)")
    args = ap.parse_args()
    path, speed = PATHS[args.path]()
    dt = 1.0 / args.rate
    x0 = initial_state(path, 0.4, 0.3)
    if args.controller == "c":
        path = c_jet_path(path)
    law = ObserverController if args.controller == "python" else CController

    def run(duration: float):
        ctrl = law(path, crazyflie(), default_gains(), speed, dt)
        t, c = time.perf_counter(), time.process_time()
        result = simulate(path, ctrl, duration, x0, dt=min(0.001, dt))
        return time.perf_counter() - t, time.process_time() - c, result

    run(0.5)  # warm-up
    walls, cpus, loops = [], [], []
    for i in range(args.repeat):
        wall, cpu, result = run(args.duration)
        walls.append(wall)
        cpus.append(cpu)
        loops.append(result.meta["wall_time_loop_s"])
        print(f"run {i + 1}: {wall:.3f} s wall ({args.duration / wall:.1f}x real time), "
              f"{cpu:.3f} s CPU, loop {result.meta['wall_time_loop_s']:.3f} s wall")
    med = statistics.median(walls)
    samples = round(args.duration * args.rate)
    print(f"{args.path}, {args.duration:g} s flight, observer controller ({args.controller}) at {args.rate:g} Hz, "
          f"plant RK4 1 ms: median {med:.3f} s wall = {args.duration / med:.1f}x real time "
          f"({statistics.median(cpus):.3f} s CPU = {args.duration / statistics.median(cpus):.1f}x; "
          f"loop {statistics.median(loops):.3f} s; "
          f"{1e6 * statistics.median(loops) / samples:.0f} us per controller sample incl. plant)")


if __name__ == "__main__":
    main()
