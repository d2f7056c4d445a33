"""Write the figures of an embedded run as JSON into the build folder (read by bench/report.py).

    python figures.py m4-run RUN.txt EXIT_CODE OUT.json    # the image's QP_FIGURES line + verdict
    python figures.py callgrind CALLGRIND.out STEPS OUT.json  # instructions of qp_step (callgrind)
"""

from __future__ import annotations

import json
import pathlib
import sys

PREFIX = "QP_FIGURES "


def m4_run(run: pathlib.Path, exit_code: int) -> dict:
    """The figures the M4 image printed (one ``QP_FIGURES {...}`` line) and whether it passed."""
    lines = [ln[len(PREFIX):] for ln in run.read_text(encoding="utf-8", errors="replace").splitlines()
             if ln.startswith(PREFIX)]
    figures = json.loads(lines[-1]) if lines else {}
    return {**figures, "passed": exit_code == 0 and bool(lines)}


def callgrind(out: pathlib.Path, steps: int) -> dict:
    """Instructions inside qp_step from callgrind's output file (its ``summary:``/``totals:`` line)."""
    total = None
    for line in out.read_text(encoding="utf-8").splitlines():
        if line.startswith(("summary:", "totals:")):
            total = int(line.split()[1])
    if total is None:
        raise ValueError(f"{out}: no summary or totals line (is it a callgrind output file?)")
    return {"total": total, "steps": steps, "per_step": total // steps}


def main(argv: list[str]) -> int:
    if len(argv) != 4 or argv[0] not in ("m4-run", "callgrind"):
        print(__doc__, file=sys.stderr)
        return 2
    kind, source, number, target = argv
    figures = m4_run(pathlib.Path(source), int(number)) if kind == "m4-run" else callgrind(
        pathlib.Path(source), int(number))
    pathlib.Path(target).write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
