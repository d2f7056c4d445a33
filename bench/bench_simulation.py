"""Closed-loop simulation speed: a 20 s flight of the observer-based
controller at 500 Hz (plant RK4 at 1 ms) in Python, target <= 1 s wall (>= 20x real time).

    python -m bench.bench_simulation            # default: 5 repetitions
    python -m bench.bench_simulation --repeat 9 --path helix

Prints the wall time of each run (the whole ``simulate`` call: controller and plant loop plus
the post-processing of the recorded states), the median, the real-time factor, the loop alone,
and the microseconds per controller sample. A first short run warms up the generated functions
(their one-time translation to Python) and is not counted. Wall time depends on the machine's
load (other processes on the 2 cores): the CPU time of the process is printed too.
"""

from __future__ import annotations

import argparse
import statistics
import time

from quadpath.control import ObserverController
from quadpath.control.tuning import default_gains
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
    args = ap.parse_args()
    path, speed = PATHS[args.path]()
    dt = 1.0 / args.rate
    x0 = initial_state(path, 0.4, 0.3)

    def run(duration: float):
        ctrl = ObserverController(path, crazyflie(), default_gains(), speed, dt)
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
    print(f"{args.path}, {args.duration:g} s flight, observer controller at {args.rate:g} Hz, "
          f"plant RK4 1 ms: median {med:.3f} s wall = {args.duration / med:.1f}x real time "
          f"({statistics.median(cpus):.3f} s CPU; loop {statistics.median(loops):.3f} s; "
          f"{1e6 * statistics.median(loops) / samples:.0f} us per controller sample incl. plant)")


if __name__ == "__main__":
    main()
