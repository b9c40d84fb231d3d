"""Compares the Rust wire types' layout (JSON on stdin, printed by the Rust test `python_layout`)
with the ctypes mirrors of qcbench.wire: the same types, sizes, alignments, field names and
offsets, and iceoryx2 type names. Prints every difference and exits 1 if there is one.

    cargo test --release --test python layout      # runs this with the Rust side's JSON
"""

import json
import sys

from qcbench.wire import WIRE_TYPES, layout


def main() -> int:
    rust = json.load(sys.stdin)
    diffs = []
    for name in sorted(set(rust) | set(WIRE_TYPES)):
        if name not in WIRE_TYPES:
            diffs.append(f"{name}: a Rust wire type without a Python mirror")
            continue
        if name not in rust:
            diffs.append(f"{name}: a Python mirror without a Rust wire type")
            continue
        r, p = rust[name], layout(WIRE_TYPES[name])
        for key in ("type_name", "size", "align"):
            if r[key] != p[key]:
                diffs.append(f"{name}: {key} is {r[key]!r} in Rust, {p[key]!r} in Python")
        # Rust sends the fields as [name, offset] pairs in declaration order.
        rf, pf = dict((n, o) for n, o in r["fields"]), p["fields"]
        if list(rf) != list(pf):
            diffs.append(f"{name}: fields are {list(rf)} in Rust, {list(pf)} in Python")
        for f in rf:
            if f in pf and rf[f] != pf[f]:
                diffs.append(f"{name}.{f}: offset {rf[f]} in Rust, {pf[f]} in Python")
    for d in diffs:
        print(f"layout differs: {d}", file=sys.stderr)
    if not diffs:
        print(f"layout: {len(rust)} wire types identical in Rust and Python")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
