"""Write the gains of the embedded closed-loop test (embedded/flight.c) as a C header, from
``quadpath.control.tuning.default_gains()``, so the M4 flight always flies the gains the Python
controller uses by default (eq. 21 gamma, observer a and k, sat_N levels N).

    python flight_gains.py OUT.h

The header is rewritten only when its text changes (make then rebuilds only what depends on it).
"""

from __future__ import annotations

import pathlib
import sys

from quadpath.control.tuning import default_gains


def header_text() -> str:
    """The C header with ``QP_FLIGHT_GAMMA``, ``QP_FLIGHT_K``, ``QP_FLIGHT_A`` and ``QP_FLIGHT_N``."""
    g = default_gains()

    def lits(values) -> str:
        return ", ".join(f"QP_R({float(v)!r})" for v in values)

    return (
        "/* Written by embedded/flight_gains.py from quadpath.control.tuning.default_gains(): do not edit. */\n"
        "#ifndef QP_FLIGHT_GAINS_H\n#define QP_FLIGHT_GAINS_H\n"
        f"#define QP_FLIGHT_GAMMA {{{lits(g.gamma)}}}\n"
        f"#define QP_FLIGHT_K QP_R({float(g.k)!r})\n"
        f"#define QP_FLIGHT_A {{{lits(g.a)}}}\n"
        f"#define QP_FLIGHT_N {{{lits(g.N)}}}\n"
        f"#define QP_FLIGHT_GAINS_TEXT \"gamma {tuple(g.gamma)}, k {g.k:g}, a {tuple(g.a)}, N {tuple(g.N)}\"\n"
        "#endif\n"
    )


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: flight_gains.py OUT.h", file=sys.stderr)
        return 2
    out = pathlib.Path(argv[0])
    text = header_text()
    if not out.is_file() or out.read_text(encoding="utf-8") != text:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    g = default_gains()
    print(f"flight gains (quadpath.control.tuning.default_gains): gamma {g.gamma}, k {g.k:g}, a {g.a}, N {g.N}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
