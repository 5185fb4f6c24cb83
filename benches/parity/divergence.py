"""How far two step traces of the same actions drift apart, step by step: each joint's
position, the torso's height and pitch, after 1, 10, 20, 50 and 100 steps.

    python divergence.py --reference pybullet.jsonl --trace here.jsonl [--label NAME] [--json]

Both traces are Roboschool walkers' (8 torso entries, then a relative position and a scaled
velocity per joint, then the feet's contacts); the robot's joint count is read from the
observation's length and `--feet`. A joint's divergence is the absolute difference of its
relative positions, in half-ranges of the joint (1 is half the joint's whole range); the
torso's height is in metres (entry 0, the height above the start), its pitch in radians
(entry 7). The figure at step k is the median over the seeds whose episodes reach step k in
both traces (the observation step k's action was chosen on), with how many seeds that is.
Needs only the standard library.
"""

import argparse
import json
import statistics
import sys
from collections import defaultdict

STEPS = [1, 10, 20, 50, 100]
TORSO = 8


def read(path):
    steps = defaultdict(dict)
    with open(path) as f:
        for line in f:
            if line.strip():
                row = json.loads(line)
                steps[row["seed"]][row["step"]] = row["observation"]
    return steps


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", required=True, help="the other simulator's trace")
    parser.add_argument("--trace", required=True, help="this simulator's trace")
    parser.add_argument("--feet", type=int, default=1, help="contact flags at the end (Hopper 1, Walker2D 2, HalfCheetah 6)")
    parser.add_argument("--joints", default="", help="joint names, comma-separated, for the table")
    parser.add_argument("--label", default="")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--row", action="store_true",
                        help="one Markdown row: the label, then at each step the torso's pitch and the mean of the joints' divergences")
    args = parser.parse_args()
    reference, here = read(args.reference), read(args.trace)
    seeds = sorted(set(reference) & set(here))
    if not seeds:
        sys.exit("the traces share no seed")
    width = len(reference[seeds[0]][0])
    n_joints = (width - TORSO - args.feet) // 2
    if n_joints <= 0 or TORSO + 2 * n_joints + args.feet != width:
        sys.exit(f"an observation of {width} entries is not 8 + 2 x joints + {args.feet} feet")
    names = args.joints.split(",") if args.joints else [f"joint {j}" for j in range(n_joints)]
    columns = ["torso height (m)", "torso pitch (rad)"] + [f"{n} (half-ranges)" for n in names]
    rows = []
    for k in STEPS:
        diffs = defaultdict(list)
        for seed in seeds:
            a, b = reference[seed].get(k), here[seed].get(k)
            if a is None or b is None:
                continue
            diffs[columns[0]].append(abs(a[0] - b[0]))
            diffs[columns[1]].append(abs(a[7] - b[7]))
            for j in range(n_joints):
                diffs[columns[2 + j]].append(abs(a[TORSO + 2 * j] - b[TORSO + 2 * j]))
        count = len(diffs[columns[0]])
        rows.append({"step": k, "seeds": count,
                     **{c: (statistics.median(diffs[c]) if count else None) for c in columns}})
    if args.row:
        cells = []
        for row in rows:
            if row["seeds"] == 0:
                cells.append("–")
                continue
            joints = statistics.mean(row[c] for c in columns[2:])
            cells.append(f"{row[columns[1]]:.3f} / {joints:.3f} ({row['seeds']})")
        print(f"| {args.label} | " + " | ".join(cells) + " |")
        return
    if args.json:
        print(json.dumps({"label": args.label, "seeds": len(seeds), "rows": rows}, indent=2))
        return
    print(f"{args.label + ': ' if args.label else ''}median absolute divergence over {len(seeds)} seeds")
    print("| step | seeds | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for row in rows:
        cells = ["–" if row[c] is None else f"{row[c]:.3f}" for c in columns]
        print(f"| {row['step']} | {row['seeds']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
