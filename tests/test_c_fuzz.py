"""Robustness fuzz of the C controller: >= 100k random inputs (NaN, Inf, huge and random-bit
measurements, far positions, time jumps, huge and frozen timestamps, a flaky jet provider,
re-initialisations with invalid parameters, NULL arguments, a zeroed struct, jet queries) into
qp_step under AddressSanitizer and UndefinedBehaviorSanitizer, in double and in float
(embedded/fuzz_host.c states the checks: statuses, forces within [0, Fmax], invalid input is
rejected, recovery when good measurements return, no step leaves non-finite state).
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
N_INPUTS = 120_000


def _sanitizers_available(tmp: pathlib.Path) -> bool:
    cc = os.environ.get("CC", "cc")
    src = tmp / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    proc = subprocess.run([cc, "-fsanitize=address,undefined", str(src), "-o", str(tmp / "probe")],
                          capture_output=True, check=False)
    return proc.returncode == 0


@pytest.fixture(scope="module")
def fuzz_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    if shutil.which("make") is None or not _sanitizers_available(tmp):
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true: make or the ASan/UBSan runtime (libasan, libubsan) is missing")
        pytest.skip("make or the ASan/UBSan runtime is missing")
    env = dict(os.environ, QUADPATH_CACHE_DIR=str(tmp / "cache"),
               ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    cmd = ["make", "-C", str(EMBEDDED), "fuzz", f"BUILD={tmp / 'build'}", f"PYTHON={sys.executable}",
           f"FUZZ_N={N_INPUTS}", "FUZZ_SEED=2024"]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900, check=False)


def test_fuzz_is_clean_in_double_and_float(fuzz_run):
    out = fuzz_run.stdout + fuzz_run.stderr
    assert fuzz_run.returncode == 0, out[-4000:]
    assert "ERROR: AddressSanitizer" not in out and "runtime error" not in out
    lines = re.findall(r"fuzz \((double|float)\): (\d+) inputs .*?, (\d+) recoveries after junk, "
                       r"(\d+) rejected inits, (\d+) NULL/zeroed checks, (\d+) jet faults, (\d+) jet queries, "
                       r"(\d+) poisoned-state events, (\d+) failures", out)
    print("\n".join(line for line in out.splitlines() if line.startswith("fuzz (")))
    assert {p for p, *_ in lines} == {"double", "float"}
    for _precision, n, recoveries, rejected, nulls, jet_faults, jets, poisoned, failures in lines:
        assert int(n) >= 100_000
        assert int(poisoned) == 0
        assert int(failures) == 0
        assert int(recoveries) > 10 and int(rejected) > 10 and int(jets) > 1000
        assert int(nulls) > 10 and int(jet_faults) > 1000


def test_fuzz_counts_every_status(fuzz_run):
    out = fuzz_run.stdout
    found = list(re.finditer(r"status ok (\d+) bad (\d+) projfail (\d+) uninit (\d+) reset (\d+)", out))
    assert len(found) == 2, out[-2000:]
    for m in found:
        assert all(int(v) > 100 for v in m.groups()[:4]), m.group(0)
