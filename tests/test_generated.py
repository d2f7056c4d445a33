"""generated/ is what `make derive` writes now, reproducibly, and the C compiles strictly."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from curves import CURVES, random_states
from quadpath.control.compiled import fast_function
from quadpath.normal_form import generated_function

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"


def _files(directory: Path) -> dict[str, bytes]:
    return {p.relative_to(directory).as_posix(): p.read_bytes() for p in sorted(directory.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts and p.name != "__init__.py"}


def _derive(out_dir: Path, seed: str) -> dict[str, bytes]:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    subprocess.run([sys.executable, "-m", "quadpath.derive.codegen", "--clean", str(out_dir)],
                   check=True, env=env, capture_output=True)
    return _files(out_dir)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    return _derive(tmp_path_factory.mktemp("derive_a"), "0")


def test_committed_generated_files_are_current(fresh):
    committed = _files(GENERATED)
    assert sorted(committed) == sorted(fresh), "generated/ file list is stale: run `make derive`"
    stale = [name for name in fresh if committed[name] != fresh[name]]
    assert not stale, f"generated/ is stale (run `make derive`): {stale}"


def test_derive_is_byte_reproducible_across_hash_seeds(fresh, tmp_path):
    again = _derive(tmp_path / "b", "4242")
    assert again == fresh


def test_manifest_lists_functions_with_shapes_counts_and_versions():
    manifest = json.loads((GENERATED / "manifest.json").read_text())
    functions = {f["name"]: f for f in manifest["functions"]}
    for name in ("normal_form", "nominal_b", "deviations", "normal_form_yawref", "nominal_b_yawref",
                 "deviations_yawref", "normal_form_b", "normal_form_q", "normal_form_b_yawref",
                 "normal_form_q_yawref"):
        assert name in functions
        assert functions[name]["n_instructions"] > 0
    nf = functions["normal_form"]
    assert [i["name"] for i in nf["inputs"]] == ["x", "sigma", "jet", "params"]
    assert [i["shape"] for i in nf["inputs"]] == [[16, 1], [1, 1], [18, 1], [2, 1]]
    assert [o["shape"] for o in nf["outputs"]] == [[16, 1], [4, 1], [4, 4]]
    for part, shape, full in (("b", [4, 4], 2), ("q", [4, 1], 1)):
        for suffix in ("", "_yawref"):
            entry = functions[f"normal_form_{part}{suffix}"]
            assert entry["inputs"] == functions["normal_form" + suffix]["inputs"]
            assert entry["outputs"] == [{"name": part, "shape": shape}]
            # the subset drops the instructions its output does not need
            assert entry["n_instructions"] < functions["normal_form" + suffix]["n_instructions"]
            assert functions["normal_form" + suffix]["outputs"][full]["name"] == part
    assert set(manifest["tools"]) == {"casadi", "sympy", "jinja2"}
    assert len(manifest["derive_sources_sha256"]) == 64
    text = json.dumps(manifest).lower()
    assert '"timestamp"' not in text and not re.search(r"\d{4}-\d{2}-\d{2}", text), "no dates in the manifest"


def test_normal_form_is_within_1_5x_of_the_automatic_differentiation_baseline():
    manifest = json.loads((GENERATED / "manifest.json").read_text())
    counts = {f["name"]: f["n_instructions"] for f in manifest["functions"]}
    for name, baseline in manifest["ad_baseline_n_instructions"].items():
        assert counts[name] <= 1.5 * baseline, f"{name}: {counts[name]} vs AD {baseline}"


@pytest.mark.parametrize("curve", sorted(CURVES))
@pytest.mark.parametrize("suffix", ["", "_yawref"])
def test_normal_form_b_and_q_are_the_full_functions_outputs_bit_for_bit(curve, suffix):
    """normal_form_b / normal_form_q (steps 7d, 7e) give exactly normal_form's b / q, through CasADi
    and through the compiled C the controller runs (:func:`quadpath.control.compiled.fast_function`)."""
    rng = np.random.default_rng(23)
    x, s, jets = random_states(curve, 40, rng)
    params = [9.81, 0.5]
    full, part_b, part_q = (generated_function(n + suffix) for n in ("normal_form", "normal_form_b", "normal_form_q"))
    fast_full, fast_b, fast_q = (fast_function(n + suffix) for n in ("normal_form", "normal_form_b", "normal_form_q"))
    compared = 0
    for i in range(len(s)):
        extra = [list(rng.normal(size=5) * 0.1 + [x[i, 6], 0, 0, 0, 0])] if suffix else []
        args = (x[i].tolist(), float(rng.uniform(-2, 2)), jets[i].reshape(-1).tolist(), params, *extra)
        _, q, b = full(*args)
        assert np.array(part_b(*args)).tobytes() == np.array(b).tobytes()
        assert np.array(part_q(*args)).tobytes() == np.array(q).tobytes()
        _, q_fast, b_fast = fast_full(*args)
        if not np.isfinite(b_fast + q_fast).all():  # a degenerate random yaw-reference frame
            continue
        assert np.array(fast_b(*args)[0]).tobytes() == np.array(b_fast).tobytes()
        assert np.array(fast_q(*args)[0]).tobytes() == np.array(q_fast).tobytes()
        compared += 1
    assert compared > len(s) // 2


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
@pytest.mark.parametrize("variant, source, flags", [
    ("host", "host/quadpath_model.c", []),
    ("embedded", "embedded/quadpath_model_f32.c", ["-fsingle-precision-constant", "-Wdouble-promotion"]),
])
def test_generated_c_compiles_strictly(tmp_path, variant, source, flags):
    """C99 -Wall -Wextra -Werror -pedantic; CasADi's unused work-array parameters are the only waiver."""
    command = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wno-unused-parameter",
               *flags, "-c", str(GENERATED / source), "-o", str(tmp_path / f"{variant}.o")]
    subprocess.run(command, check=True, capture_output=True, text=True)
    if variant == "embedded":
        symbols = subprocess.run(["nm", "-u", str(tmp_path / f"{variant}.o")], check=True, capture_output=True,
                                 text=True).stdout.split()
        math = [s for s in symbols if s in {"sin", "cos", "tan", "sqrt", "atan2", "tanh", "exp", "log", "pow"}]
        assert not math, f"double math in the float build: {math}"
