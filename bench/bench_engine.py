"""The C flight engine's speed: one 20 s flight of the observer-based controller at 500 Hz (plant
RK4 at 1 ms), target >= 500x real time for the whole ``simulate(..., engine="c")`` call including
the post-processing of the recorded states; the Python engine's figure for comparison.

    python -m bench.bench_engine                      # figure-eight, 9 C runs, 3 Python runs
    python -m bench.bench_engine --path helix --repeat 15

Prints each engine's median wall time, its real-time factor and the CPU time of the process over
the same runs (wall time depends on the load of the machine's other processes; the CPU time
does less). Building the C library and emitting the curve's C jet happen once, in a first
short flight that is not counted (they are cached per controller and on disk).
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


def _time(fly, repeat: int) -> tuple[float, float]:
    walls = []
    cpu0 = time.process_time()
    for _ in range(repeat):
        t0 = time.perf_counter()
        fly()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), (time.process_time() - cpu0) / repeat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9, help="C engine runs")
    ap.add_argument("--python-repeat", type=int, default=3, help="Python engine runs (0: skip)")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--path", choices=sorted(PATHS), default="figure-eight")
    args = ap.parse_args()
    path, speed = PATHS[args.path]()
    controller = ObserverController(path, crazyflie(), default_gains(), speed, 1.0 / 500.0)
    x0 = initial_state(path, offset_e1=0.4, offset_e2=0.3)

    def fly(engine: str, duration: float = args.duration):
        return simulate(path, controller, duration, x0, dt=1e-3, engine=engine)

    fly("c", 0.1)  # build the library, emit the curve's C jet (cached)
    fly("python", 0.1)
    print(f"{args.path}, {args.duration:g} s at 500 Hz, plant RK4 at 1 ms, whole simulate() call incl. "
          "post-processing")
    for engine, repeat in (("c", args.repeat), ("python", args.python_repeat)):
        if repeat <= 0:
            continue
        wall, cpu = _time(lambda e=engine: fly(e), repeat)
        print(f"  engine {engine:6s}: median wall {1e3 * wall:8.1f} ms over {repeat} runs = "
              f"{args.duration / wall:7.1f}x real time (CPU {1e3 * cpu:.1f} ms per run = "
              f"{args.duration / cpu:.1f}x)")


if __name__ == "__main__":
    main()
