"""Where the Python engine's time goes: CPU microseconds per controller sample, by component, for
the flight of bench.bench_engine (observer-based controller at 500 Hz, plant RK4 at 1 ms).

    python -m bench.bench_python_engine                  # figure-eight, 5 s, 3 runs
    python -m bench.bench_python_engine --duration 20 --repeat 1
    python -m bench.bench_python_engine --floor          # the arithmetic floor of a sample

First the uninstrumented CPU time of the whole ``simulate(..., engine="python")`` call, then one
instrumented flight: every listed function is wrapped by a timer (``time.process_time``) that
charges its own time, less that of the wrapped functions it calls, so the rows add up to the
instrumented total. The timers cost ~1 us per call, charged to the caller's row ("other"), so
the instrumented total exceeds the uninstrumented one.

``--floor`` instead counts the bytecode instructions one sample executes (``sys.settrace``
opcode events over a 1 s flight, every Python frame: law, plant, loop) and times the cheapest
form of a float operation in this interpreter (``w = a * b`` on local floats, straight-line):
the BINARY_OP count times that cost bounds the sample from below, whatever the code around the
arithmetic (the law's arithmetic is fixed: the C twin runs the same operations in the same order).
"""

from __future__ import annotations

import argparse
import dis
import math
import sys
import time
from collections import Counter, defaultdict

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
    path.jet_flat = timers.wrap("path: jet_flat (18)", path.jet_flat)
    path.jet2 = timers.wrap("path: jet2 (Newton, GL4 nodes)", path.jet2)
    controller.step = timers.wrap("control: step, the rest (observer_law.step itself)", controller.step)
    plant.steps = timers.wrap("plant: 2 RK4 steps (flight.plant.Plant.steps)", plant.steps)


def _bytecodes(fly) -> Counter:
    """Opcode names executed by ``fly()`` in every Python frame (``sys.settrace``)."""
    ops: Counter = Counter()
    names = dis.opname

    def local(frame, event, arg):
        if event == "opcode":
            ops[names[frame.f_code.co_code[frame.f_lasti]]] += 1
        return local

    def tracer(frame, event, arg):
        frame.f_trace_opcodes = True
        frame.f_trace_lines = False
        return local

    sys.settrace(tracer)
    try:
        fly()
    finally:
        sys.settrace(None)
    return ops


def _math_calls(fly) -> int:
    """Calls of ``math`` functions made by ``fly()`` (``sys.setprofile`` c_call events)."""
    count = 0

    def profile(frame, event, arg):
        nonlocal count
        if event == "c_call" and getattr(arg, "__module__", None) == "math":
            count += 1

    sys.setprofile(profile)
    try:
        fly()
    finally:
        sys.setprofile(None)
    return count


def _straight_line_cost(statement: str, n: int = 4000, repeat: int = 200) -> float:
    """CPU seconds of one ``statement`` (``w{k}`` from ``w{k - 1}`` and ``w{k - 2}``, local floats)
    in straight-line code, best of 5."""
    lines = ["def f(w0, w1, cos=math.cos):"]
    for k in range(2, n + 2):
        lines.append(f"    w{k} = " + statement.format(a=f"w{k - 1}", b=f"w{k - 2}", op="+-*"[k % 3]))
    lines.append(f"    return w{n + 1}")
    namespace: dict = {"math": math}
    exec(compile("\n".join(lines), "<straight line>", "exec"), namespace)  # noqa: S102 - our own code
    f = namespace["f"]
    best = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(repeat):
            f(0.5000001, 0.4999999)
        best = min(best, time.process_time() - t0)
    return best / (repeat * n)


def floor(path, controller, x0) -> None:
    """Print the bytecodes per sample and the arithmetic floor (``--floor``)."""
    duration = 1.0
    samples = round(duration * 500) + 1
    simulate(path, controller, 0.1, x0, dt=1e-3)

    def fly():
        return simulate(path, controller, duration, x0, dt=1e-3)

    ops = _bytecodes(fly)
    total, binops, calls = sum(ops.values()), ops["BINARY_OP"] / samples, ops["CALL"] / samples
    maths = _math_calls(fly) / samples
    op = _straight_line_cost("{a} {op} {b}")
    call = _straight_line_cost("cos({a})")
    least = binops * op + maths * call
    print(f"{path.__class__.__name__}, {duration:g} s at 500 Hz ({samples} samples), Python engine, per sample: "
          f"{total / samples:.0f} bytecode instructions, {binops:.0f} BINARY_OP (the float arithmetic and a few "
          f"index sums), {calls:.0f} calls of which {maths:.0f} to math functions")
    print(f"straight-line code, local floats: one float operation {1e9 * op:.1f} ns CPU, one math.cos call "
          f"{1e9 * call:.1f} ns -> the arithmetic alone takes >= {1e6 * least:.1f} us per sample "
          f"({1e6 * binops * op:.1f} + {1e6 * maths * call:.1f}); 60x real time at 500 Hz leaves "
          f"{1e6 / 500 / 60:.1f} us per sample for everything")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3, help="uninstrumented runs")
    ap.add_argument("--path", choices=sorted(PATHS), default="figure-eight")
    ap.add_argument("--floor", action="store_true", help="bytecodes per sample and the arithmetic floor")
    args = ap.parse_args()
    path, speed = PATHS[args.path]()
    controller = ObserverController(path, crazyflie(), default_gains(), speed, 1.0 / 500.0)
    x0 = initial_state(path, offset_e1=0.4, offset_e2=0.3)
    if args.floor:
        floor(path, controller, x0)
        return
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
