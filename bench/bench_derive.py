"""Benchmark of the derive/ half: derivation + code generation time, instruction counts, call times.

Run: `make bench` (or `.venv/bin/python -m bench.bench_derive`). Prints one figure per line.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def derive_seconds() -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "quadpath.derive.codegen", "--clean", out], check=True,
                       capture_output=True)
        return time.perf_counter() - start


def call_times(n_single: int = 2000, n_batch: int = 10000) -> tuple[float, float]:
    import quadpath

    sys.path.insert(0, str(ROOT / "tests"))
    from curves import random_states

    x, s, jets = random_states("helix", n_batch, np.random.default_rng(0))
    sigma = np.zeros(n_batch)
    quadpath.normal_form(x[0], s[0], 0.0, jets[0])
    start = time.perf_counter()
    for i in range(n_single):
        quadpath.normal_form(x[i], s[i], 0.0, jets[i])
    single = (time.perf_counter() - start) / n_single
    quadpath.normal_form_batch(x[:10], s[:10], sigma[:10], jets[:10])
    start = time.perf_counter()
    quadpath.normal_form_batch(x, s, sigma, jets)
    batch = (time.perf_counter() - start) / n_batch
    return single, batch


def main() -> None:
    print(f"make derive (derivation + code generation, clean output dir): {derive_seconds():.2f} s")
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    counts = {f["name"]: f["n_instructions"] for f in manifest["functions"]}
    for name, baseline in manifest["ad_baseline_n_instructions"].items():
        print(f"{name}: {counts[name]} CasADi instructions vs {baseline} by AD with cse "
              f"(ratio {counts[name] / baseline:.2f})")
    for name in ("nominal_b", "deviations"):
        print(f"{name}: {counts[name]} CasADi instructions")
    single, batch = call_times()
    print(f"quadpath.normal_form: {single * 1e6:.1f} us per call (validated, single state)")
    print(f"quadpath.normal_form_batch: {batch * 1e6:.2f} us per state (10000 states)")


if __name__ == "__main__":
    main()
