"""Write what the embedded closed-loop test (embedded/flight.c) gives ``qp_init`` as a C header:
the Crazyflie params, ``quadpath.control.tuning.default_gains()`` (eq. 21 gamma, observer a and
k, sat_N levels N) with the along-path LQG the Crazyflie takes by default (R16,
``quadpath.control.along_path.along_path_gains``) and the observer tables Python computes for them at
500 Hz (``quadpath.control.c_config``), so the M4 flight always flies the numbers a scenario of the
Crazyflie flies by default.

    python flight_gains.py OUT.h [GAINS.json]

GAINS.json (optional) records the gains for bench/report.py.

The header is rewritten only when its text changes (make then rebuilds only what depends on it).
"""

from __future__ import annotations

import json
import pathlib
import sys
from dataclasses import replace

from quadpath.control.along_path import along_path_gains
from quadpath.control.c_config import controller_config, header_text
from quadpath.control.tuning import Gains, default_gains
from quadpath.flight.vehicle import crazyflie

DT = 0.002
SPEED = 1.0
POS_LIMIT = 1000.0


def gains() -> Gains:
    """The default gains with the Crazyflie's along-path LQG (as a scenario builds them)."""
    kf_s, kc_s, nu_s, _cost = along_path_gains(crazyflie(), 0.0, 1.0, DT)
    return replace(default_gains(), kf_s=kf_s, kc_s=kc_s, nu_s=nu_s)


def config() -> dict:
    """qp_params, qp_gains and qp_observer of the flight (field -> value)."""
    return controller_config(crazyflie(), gains(), SPEED, DT, pos_limit=POS_LIMIT)


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2):
        print("usage: flight_gains.py OUT.h [GAINS.json]", file=sys.stderr)
        return 2
    out = pathlib.Path(argv[0])
    text = header_text(config(), "qp_flight", "QP_FLIGHT_GAINS_H", "embedded/flight_gains.py")
    if not out.is_file() or out.read_text(encoding="utf-8") != text:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    g = gains()
    if len(argv) == 2:
        figures = {"gamma": list(g.gamma), "k": g.k, "a": list(g.a), "N": list(g.N), "dt": DT, "speed": SPEED,
                   "along_path_kf": list(g.kf_s), "along_path_kc": list(g.kc_s), "along_path_nu": g.nu_s}
        pathlib.Path(argv[1]).write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    print(f"flight gains (default_gains, R16 along-path LQG): gamma {g.gamma}, k {g.k:g}, a {g.a}, N {g.N}, "
          f"kf_s {g.kf_s}, kc_s {g.kc_s}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
