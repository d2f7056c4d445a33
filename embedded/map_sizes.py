"""Bytes of .text and .rodata that each object contributes to a linked image, from a GNU ld map.

    python map_sizes.py [--json OUT.json] build/quadpath_m4.map quadpath_controller.o qp_spline.o quadpath_model_f32.o

prints one line per object and the total of the objects named (after --gc-sections, so only the
code that is linked: the controller's share of the firmware image).
"""

from __future__ import annotations

import json
import re
import sys
from collections import defaultdict

LINE = re.compile(r"^\s+(0x[0-9a-fA-F]+)\s+(0x[0-9a-fA-F]+)\s+(\S+\.o)\s*$")
SECTION = re.compile(r"^ (\.(?:text|rodata)\S*)(.*)$")


def main(argv: list[str]) -> int:
    out_json = None
    if len(argv) > 2 and argv[1] == "--json":
        out_json, argv = argv[2], [argv[0], *argv[3:]]
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    sizes: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    pending = None
    in_map = False  # the "Discarded input sections" listed first are not in the image
    with open(argv[1], encoding="utf-8") as f:
        for raw in f:
            line = raw.rstrip("\n")
            if not in_map:
                in_map = line.startswith("Linker script and memory map")
                continue
            m = SECTION.match(line)
            if m:
                pending = m.group(1)
                rest = m.group(2)
                m2 = LINE.match(rest) if rest.strip() else None
                if m2:
                    kind = "text" if pending.startswith(".text") else "rodata"
                    sizes[m2.group(3)][kind] += int(m2.group(2), 16)
                    pending = None
                continue
            if pending is not None:
                m2 = LINE.match(line)
                if m2:
                    kind = "text" if pending.startswith(".text") else "rodata"
                    sizes[m2.group(3)][kind] += int(m2.group(2), 16)
                pending = None
    wanted = argv[2:]
    total_text = total_ro = 0
    figures: dict[str, dict[str, int]] = {}
    for name in wanted:
        match = [k for k in sizes if k.endswith("/" + name) or k == name]
        text = sum(sizes[k]["text"] for k in match)
        ro = sum(sizes[k]["rodata"] for k in match)
        total_text += text
        total_ro += ro
        figures[name] = {"text": text, "rodata": ro}
        print(f"{name:28s} .text {text:7d}  .rodata {ro:6d}")
    print(f"{'controller total':28s} .text {total_text:7d}  .rodata {total_ro:6d}")
    if out_json is not None:
        with open(out_json, "w", encoding="utf-8") as f:
            json.dump({"objects": figures, "total": {"text": total_text, "rodata": total_ro}}, f, indent=2,
                      sort_keys=True)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
