"""Where the Python engine's time goes: CPU microseconds per controller sample, by component, for
the flight of bench.bench_engine (observer-based controller at 500 Hz, plant RK4 at 1 ms).

    python -m bench.bench_python_engine                  # figure-eight, 5 s, 3 runs
    python -m bench.bench_python_engine --duration 20 --repeat 1

First the uninstrumented CPU time of the whole ``simulate(..., engine="python")`` call, then one
instrumented flight: every listed function is wrapped by a timer (``time.process_time``) that
charges its own time, less that of the wrapped functions it calls, so the rows add up to the
instrumented total. The timers cost ~1 us per call, charged to the caller's row ("other"), so
the instrumented total exceeds the uninstrumented one.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

from quadpath.control import ObserverController, observer_law
from quadpath.control.tuning import default_gains
from quadpath.flight.plant import Plant
from quadpath.flight.vehicle import crazyflie
from quadpath.simulate import initial_state, simulate

from bench.bench_engine import PATHS

# the functions of quadpath.control.observer_law's namespace that are timed, with their rows
LAW = {"arc_increment": "control: arc increment (step 4)", "newton": "control: Newton (step 3)",
       "path_feedforward": "control: path feed-forward (step 7e)", "governor": "control: governor (step 7b)",
       "lu_solve4": "control: LU solve (step 7f)", "reference_thrust": "control: reference thrust (step 7a)"}


class _Timers:
    def __init__(self) -> None:
        self.own: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack = [0.0]

    def wrap(self, row: str, fn):
        clock, stack, own, calls = time.process_time, self._stack, self.own, self.calls

        def timed(*args, **kwargs):
            stack.append(0.0)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                own[row] += dt - stack.pop()
                calls[row] += 1
                stack[-1] += dt

        return timed


def _instrument(timers: _Timers, controller, plant, path) -> None:
    for name, row in LAW.items():
        setattr(observer_law, name, timers.wrap(row, getattr(observer_law, name)))
    for attr, row in (("_normal_form_b", "generated normal_form_b (b at the reference state, step 7d)"),
                      ("_normal_form_q", "generated normal_form_q (q at the flat state, step 7e)"),
                      ("_deviations", "generated deviations (step 5)"),
                      ("_nominal_b", "generated nominal_b (step 7d fallback)")):
        setattr(controller, attr, timers.wrap(row, getattr(controller, attr)))
    controller.observer.update = timers.wrap("control: observer update (step 6)", controller.observer.update)
    controller._mixer.from_extension = timers.wrap("control: forces (step 8)", controller._mixer.from_extension)
    path.jet = timers.wrap("path: jet (6, 3)", path.jet)
    path.jet2 = timers.wrap("path: jet2 (Newton, GL4 nodes)", path.jet2)
    controller.step = timers.wrap("control: step, the rest (observer_law.step itself)", controller.step)
    plant.steps = timers.wrap("plant: 2 RK4 steps (flight.plant.Plant.steps)", plant.steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3, help="uninstrumented runs")
    ap.add_argument("--path", choices=sorted(PATHS), default="figure-eight")
    args = ap.parse_args()
    path, speed = PATHS[args.path]()
    controller = ObserverController(path, crazyflie(), default_gains(), speed, 1.0 / 500.0)
    x0 = initial_state(path, offset_e1=0.4, offset_e2=0.3)
    samples = round(args.duration * 500) + 1
    plant = Plant(controller.vehicle, g=controller.g, limit_forces=controller.limit_forces)

    def fly():
        return simulate(path, controller, args.duration, x0, plant=plant, dt=1e-3)

    fly()
    cpu0 = time.process_time()
    for _ in range(args.repeat):
        fly()
    cpu = (time.process_time() - cpu0) / args.repeat
    print(f"{args.path}, {args.duration:g} s at 500 Hz ({samples} samples), Python engine, whole "
          f"simulate() call: CPU {1e3 * cpu:.1f} ms = {1e6 * cpu / samples:.1f} us per sample = "
          f"{args.duration / cpu:.1f}x real time (uninstrumented, {args.repeat} runs)")
    timers = _Timers()
    _instrument(timers, controller, plant, path)
    cpu0 = time.process_time()
    fly()
    total = time.process_time() - cpu0
    accounted = sum(timers.own.values())
    print(f"instrumented flight: CPU {1e6 * total / samples:.1f} us per sample; own time per sample:")
    rows = sorted(timers.own.items(), key=lambda kv: -kv[1])
    rows.append(("other: simulate loop, recording, post-processing, timers", total - accounted))
    for row, own in rows:
        calls = timers.calls.get(row)
        per = f"{calls / samples:5.2f} calls" if calls else " " * 11
        print(f"  {1e6 * own / samples:7.2f} us  {per}  {row}")


if __name__ == "__main__":
    main()
