"""Code generation: CasADi Functions -> generated/ (C host and embedded variants, serialized functions, manifest).

Run as ``python -m quadpath.derive.codegen [OUT_DIR]`` (``make derive``). Output is byte-reproducible:
no timestamps, sorted keys, deterministic derivation order (derive/chain.py sorts symbols by name).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import shutil
import sys
import time
from pathlib import Path

import casadi as ca

from . import ad_reference, contract
from .functions import all_functions
from .render_controller import BANNER, render_controller

DERIVE_DIR = Path(__file__).resolve().parent
C_PREFIX = "qp_"
FLOAT_MATH_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
                        "exp", "log", "sqrt", "fabs", "pow", "fmin", "fmax", "floor", "ceil", "fmod")
# The one table of C variants of the generated model; carried into the manifest ("c_variants"),
# from which the build lists, qp_model.h and quadpath.control.c_controller take their flags.
# CasADi's C fails -Wextra only on its unused work-array parameters: MODEL_WARNINGS is the waiver the
# build lists carry, so a -Wall -Wextra -Werror build compiles it.
MODEL_WARNINGS = ["-Wno-unused-parameter"]
# Unused functions and data stay out of the image: the build lists set these (the sizes in
# embedded/README.md are as built with them).
SECTION_FLAGS = ["-ffunction-sections", "-fdata-sections"]
LINK_FLAGS = ["-Wl,--gc-sections"]
VARIANTS = {
    # host: double, CasADi's default index type (casadi.external and ctypes use it)
    "host": {"file": "quadpath_model", "casadi_real": "double", "casadi_int": "long long", "include": None,
             "defines": [], "options": [], "float_math": None},
    # embedded: float with float math, int indices (Cortex-M4F); CasADi prints double literals
    # ("2."), which -fsingle-precision-constant makes float
    "embedded": {"file": "quadpath_model_f32", "casadi_real": "float", "casadi_int": "int",
                 "include": "quadpath_float_math.h", "defines": ["QP_SINGLE"],
                 "options": ["-fsingle-precision-constant"], "float_math": list(FLOAT_MATH_FUNCTIONS)},
}


def source_hash() -> str:
    """SHA-256 over the derive/ sources and templates (names and contents), in sorted order."""
    digest = hashlib.sha256()
    for path in sorted(p for p in DERIVE_DIR.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        digest.update(path.relative_to(DERIVE_DIR).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _signature(function: ca.Function, kind: str) -> list[dict]:
    count = function.n_in() if kind == "in" else function.n_out()
    name = function.name_in if kind == "in" else function.name_out
    size = function.size_in if kind == "in" else function.size_out
    return [{"name": name(i), "shape": list(size(i))} for i in range(count)]


def _c_function(function: ca.Function) -> ca.Function:
    """The same function under its C symbol name."""
    return ca.Function(C_PREFIX + function.name(), function.sx_in(), function.call(function.sx_in()),
                       function.name_in(), function.name_out(), {"cse": True})


def generate(out_dir: Path) -> list[Path]:
    """Write everything into ``out_dir``; return the written files."""
    functions = all_functions()
    written: list[Path] = []
    (out_dir / "functions").mkdir(parents=True, exist_ok=True)
    for name, function in functions.items():
        path = out_dir / "functions" / f"{name}.casadi"
        function.save(str(path))
        written.append(path)

    c_functions = [_c_function(f) for f in functions.values()]
    for variant, spec in VARIANTS.items():
        directory = out_dir / variant
        directory.mkdir(parents=True, exist_ok=True)
        generator = ca.CodeGenerator(f"{spec['file']}.c", {
            "with_header": True, "casadi_real": spec["casadi_real"], "casadi_int": spec["casadi_int"],
            "verbose": False, "indent": 2})
        if spec["include"]:
            generator.add_include(spec["include"], True)
        for function in c_functions:
            generator.add(function)
        generator.generate(str(directory) + "/")
        written += [directory / f"{spec['file']}.c", directory / f"{spec['file']}.h"]

    baseline = ad_reference.build(yaw_reference=False)["normal_form_ad"].n_instructions()
    baseline_yawref = ad_reference.build(yaw_reference=True)["normal_form_ad"].n_instructions()
    manifest = {
        "generator": BANNER,
        "contract": contract.as_manifest(),
        "derive_sources_sha256": source_hash(),
        "tools": {name: importlib.metadata.version(name) for name in ("casadi", "sympy", "jinja2")},
        "layouts": {
            "jet": "18 = row-major 6 x 3, jet[3 k + i] = d^k eta_i / ds^k",
            "yaw_jet": "5, yaw_jet[k] = d^k phi_ref / ds^k",
            "params": "(g, l)",
            "xi": "16, xi[4 k + j] = xi_{k+1}[j], j over (sigma, e1, e2, dphi)",
            "b, b0": "4 x 4, column-major in C (CasADi)",
        },
        "c_variants": {v: {"files": [f"{v}/{s['file']}.c", f"{v}/{s['file']}.h"],
                           **{key: value for key, value in s.items() if key != "file"}}
                       for v, s in VARIANTS.items()},
        "functions": [
            {"name": name, "c_name": C_PREFIX + name, "inputs": _signature(f, "in"),
             "outputs": _signature(f, "out"), "n_instructions": f.n_instructions(),
             "sz_w": f.sz_w(), "serialized": f"functions/{name}.casadi"}
            for name, f in functions.items()
        ],
        "c_flags": {"model_warnings": MODEL_WARNINGS, "sections": SECTION_FLAGS, "link": LINK_FLAGS},
        "ad_baseline_n_instructions": {"normal_form": baseline, "normal_form_yawref": baseline_yawref},
    }
    manifest_path = out_dir / "manifest.json"
    manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    written.append(manifest_path)
    written += render_controller(out_dir, json.loads(manifest_path.read_text()))
    return written


def pinned_version_mismatches() -> list[str]:
    """Generator tools whose installed version differs from the pin in constraints.txt (output may then differ)."""
    constraints = DERIVE_DIR.parent / "constraints.txt"
    if not constraints.is_file():
        return []
    pins = dict(line.strip().lower().split("==", 1) for line in constraints.read_text().splitlines() if "==" in line)
    return [f"{name} {importlib.metadata.version(name)} (pinned {pins[name]})"
            for name in ("casadi", "sympy", "jinja2") if pins.get(name, importlib.metadata.version(name))
            != importlib.metadata.version(name)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Derive the normal form and generate code into OUT_DIR.")
    parser.add_argument("out_dir", nargs="?", type=Path, default=DERIVE_DIR.parent / "generated")
    parser.add_argument("--clean", action="store_true", help="remove generated files first")
    args = parser.parse_args(argv)
    mismatches = pinned_version_mismatches()
    if mismatches:
        print("warning: generated files may differ from the committed ones: " + ", ".join(mismatches),
              file=sys.stderr)
    start = time.perf_counter()
    if args.clean:
        for child in args.out_dir.glob("*"):
            if child.name in ("__init__.py",):
                continue
            shutil.rmtree(child) if child.is_dir() else child.unlink()
    written = generate(args.out_dir)
    print(f"wrote {len(written)} files to {args.out_dir} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
