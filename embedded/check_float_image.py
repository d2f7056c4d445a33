"""Fail when a Cortex-M image links double-precision code: the software double helpers of the
ARM EABI run-time (__aeabi_dadd ..., conversions __aeabi_f2d, __aeabi_i2d ..., and the libgcc
names __adddf3 ...) or a double libm function (sin, sqrt, ..., not their float versions sinf ...).

    python check_float_image.py [--nm arm-none-eabi-nm] [--json OUT.json] IMAGE.elf

Prints the offending symbols and exits 1, or prints a one-line pass and exits 0.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys

DOUBLE_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
               "asinh", "acosh", "atanh", "exp", "expm1", "log", "log1p", "log10", "pow", "sqrt",
               "hypot", "fabs", "floor", "ceil", "fmod", "fmin", "fmax", "round", "trunc", "ldexp",
               "frexp", "modf", "cbrt", "exp2", "log2", "remainder", "scalbn", "copysign")
PATTERN = re.compile(
    r"^(__aeabi_d[a-z0-9]+|__aeabi_[a-z0-9]+2d|__aeabi_d2[a-z0-9]+"
    r"|__(add|sub|mul|div|neg|eq|ne|lt|le|gt|ge|un|cmp)df[0-9]|__extendsfdf2|__truncdfsf2"
    r"|__fix(uns)?dfsi|__float(un)?sidf|__ieee754_(?!.*f$)[a-z0-9_]+"
    r"|" + "|".join(DOUBLE_MATH) + r")$"
)


def double_symbols(nm: str, image: str) -> list[str]:
    """Symbols of ``image`` that indicate double-precision arithmetic."""
    out = subprocess.run([nm, image], capture_output=True, text=True, check=True).stdout
    names = [line.split()[-1] for line in out.splitlines() if line.strip()]
    return sorted({n for n in names if PATTERN.match(n)})


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("image")
    parser.add_argument("--nm", default="arm-none-eabi-nm")
    parser.add_argument("--json", help="also write {double_symbols, passed} to this file")
    args = parser.parse_args(argv)
    bad = double_symbols(args.nm, args.image)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"double_symbols": bad, "passed": not bad}, f, indent=2, sort_keys=True)
            f.write("\n")
    if bad:
        print(f"nm-check FAILED: double-precision symbols in {args.image}: {' '.join(bad)}")
        return 1
    print(f"nm-check passed: no __aeabi_d* / double math symbols in {args.image}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
