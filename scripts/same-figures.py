#!/usr/bin/env python3
"""Whether two experiment (or run) directories hold the same figures, timing aside.

    scripts/same-figures.py OLD NEW

Every JSON and JSON-lines file under OLD is compared with the file of the same path under NEW,
value for value, leaving out wall-clock keys (seconds, steps per second, CPU time, the time breakdown), keys
that only NEW has and values that OLD left null: a newer version that adds a figure still gives
the same old ones. Paths inside
the values (a checkpoint's directory) are compared relative to their experiment. Checkpoint
weights (`.bpk`) are not compared byte for byte, since burn writes a random id with every
parameter; identical metrics and evaluations at every update are the stronger check.
Prints each file that differs and the first key where it does; exits 1 if any does.
"""

import json
import os
import re
import sys

WALL_CLOCK = re.compile(r"(second|wall|sps|cpu|elapsed|duration|per_sec|time_breakdown)", re.I)


def first_difference(old, new, path, roots):
    """The first key path where `new` does not hold `old`'s value, or None."""
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return path or "(the whole)"
        for key, value in old.items():
            if WALL_CLOCK.search(key):
                continue
            if key not in new:
                return f"{path}.{key}".lstrip(".") + " (missing)"
            found = first_difference(value, new[key], f"{path}.{key}", roots)
            if found:
                return found
        return None
    if isinstance(old, list):
        if not isinstance(new, list) or len(old) != len(new):
            return (path or "(the whole)") + " (length)"
        for i, (a, b) in enumerate(zip(old, new)):
            found = first_difference(a, b, f"{path}[{i}]", roots)
            if found:
                return found
        return None
    if old is None:
        return None  # no figure before; one measured now is an addition
    if isinstance(old, str) and isinstance(new, str):
        old, new = old.replace(roots[0], "<dir>"), new.replace(roots[1], "<dir>")
    return None if old == new else path


def read(path):
    with open(path) as f:
        if path.endswith(".jsonl"):
            return [json.loads(line) for line in f if line.strip()]
        return json.load(f)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old_root, new_root = (os.path.normpath(p) for p in sys.argv[1:])
    compared, differing = 0, 0
    for root, _, files in os.walk(old_root):
        for name in sorted(files):
            if not name.endswith((".json", ".jsonl")) or name.endswith(".done.json"):
                continue
            old = os.path.join(root, name)
            new = os.path.join(new_root, os.path.relpath(old, old_root))
            compared += 1
            if not os.path.exists(new):
                print(f"{new}: missing")
                differing += 1
                continue
            found = first_difference(read(old), read(new), "", (old_root, new_root))
            if found:
                print(f"{os.path.relpath(old, old_root)}: differs at {found}")
                differing += 1
    print(f"{compared} files compared, {differing} differ")
    sys.exit(1 if differing else 0)


if __name__ == "__main__":
    main()
