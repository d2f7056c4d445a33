"""The Cortex-M4F proof: `make -C embedded` cross-compiles the float controller, flies
the closed-loop test under qemu-system-arm (mps2-an386) against the host double reference, checks
the image for double-precision code, and reports sizes, stack and instruction counts.

Needs arm-none-eabi-gcc, libnewlib-arm-none-eabi and qemu-system-arm (and valgrind for the host
count). Without them the tests skip, except under CI=true, where they fail.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

EMBEDDED = pathlib.Path(__file__).resolve().parent.parent / "embedded"
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm", "make")
M4_FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-O2"]


def require(tools) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if not missing:
        return
    msg = (f"missing {', '.join(missing)}: apt-get install -y --no-install-recommends "
           "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm valgrind")
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true and the embedded toolchain is incomplete: {msg}")
    pytest.skip(msg)


def make(build: pathlib.Path, *targets: str, **variables: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["QUADPATH_CACHE_DIR"] = str(build.parent / "cache")
    cmd = ["make", "-C", str(EMBEDDED), *targets, f"BUILD={build}", f"PYTHON={sys.executable}",
           *(f"{k}={v}" for k, v in variables.items())]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900, check=False)


@pytest.fixture(scope="module")
def checked(tmp_path_factory):
    require(TOOLS)
    build = tmp_path_factory.mktemp("embedded") / "build"
    proc = make(build, "check")
    print(proc.stdout[-4000:])
    return build, proc


def figure(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in the output"
    return float(m.group(1))


def test_make_embedded_check_passes(checked):
    _build, proc = checked
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = proc.stdout
    assert "nm-check passed" in out
    assert "EMBEDDED CHECK PASSED" in out
    assert "objective (5)" not in out or "NOT met" not in out
    # the float flight on the M4 stays within 1 mm of the host double run
    assert figure(r"max path-error difference ([0-9.e+-]+) m", out) <= 1e-3
    assert figure(r"after transient max dist ([0-9.e+-]+) m", out) <= 0.02


def test_embedded_figures_meet_the_targets(checked):
    build, proc = checked
    assert proc.returncode == 0
    out = proc.stdout
    mean = figure(r"instructions per step mean (\d+)", out)
    worst = figure(r"instructions per step mean \d+ max (\d+)", out)
    text = figure(r"controller total\s+\.text\s+(\d+)", out)
    stack = figure(r"qp_step stack: first sample (\d+) bytes", out)
    print(f"M4: {mean:.0f} instructions per qp_step (max {worst:.0f} after the first sample), "
          f"controller .text {text:.0f} B, qp_step stack {stack:.0f} B")
    assert 1000 < mean <= 30000
    assert worst <= 30000
    assert 1000 < text <= 64 * 1024
    assert 0 < stack <= 4096
    assert (build / "m4" / "quadpath_controller.su").is_file()


def test_float_image_check_rejects_double_code(checked, tmp_path):
    build, _proc = checked
    src = tmp_path / "uses_double.c"
    src.write_text("#include <math.h>\nvolatile double x = 0.5;\n"
                   "int main(void) { return (int)(sin(x) * 3.0); }\n")
    elf = tmp_path / "uses_double.elf"
    subprocess.run(["arm-none-eabi-gcc", *M4_FLAGS, "--specs=nosys.specs", str(src), "-lm",
                    "-o", str(elf)], check=True, capture_output=True)
    script = [sys.executable, str(EMBEDDED / "check_float_image.py")]
    bad = subprocess.run([*script, str(elf)], capture_output=True, text=True, check=False)
    assert bad.returncode == 1
    assert "__aeabi_dmul" in bad.stdout and " sin" in bad.stdout
    good = subprocess.run([*script, str(build / "quadpath_m4.elf")], capture_output=True, text=True,
                          check=False)
    assert good.returncode == 0, good.stdout


def test_image_fails_on_a_mismatch_with_the_host(checked, tmp_path):
    """The M4 image exits non-zero when its flight differs from the host reference (here a
    reference with one path-error sample moved by 2 mm)."""
    build, proc = checked
    assert proc.returncode == 0
    copy = tmp_path / "build"
    shutil.copytree(build, copy, symlinks=True)
    ref = (build / "flight_reference.h").read_text()
    head, sep, tail = ref.partition("static const qp_real qp_ref_dist")
    first = re.search(r"QP_R\(([0-9.e+-]+)\)", tail)
    assert first
    moved = tail.replace(first.group(0), f"QP_R({float(first.group(1)) + 2e-3:.9e})", 1)
    bad_ref = tmp_path / "bad_reference.h"
    bad_ref.write_text(head + sep + moved)
    run = make(copy, "run", REFERENCE=str(bad_ref))
    assert run.returncode != 0, run.stdout[-2000:]
    assert "FAIL: the float flight differs from the host reference" in run.stdout
    assert "EMBEDDED CHECK FAILED" in run.stdout


def test_host_instructions_per_step_callgrind(checked):
    require(("valgrind",))
    build, _proc = checked
    proc = make(build, "callgrind")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    per_step = figure(r"instructions in 10000 steps \(first one with the global search\), (\d+) per step",
                      proc.stdout)
    print(f"host callgrind: {per_step:.0f} instructions per qp_step (double)")
    assert 1000 < per_step <= 25000
