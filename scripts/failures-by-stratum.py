#!/usr/bin/env python3
"""Held-out failures by stratum, per seed and arm, at the first and the last checkpoint of an
experiment directory's runs, and their totals: the figures a family's criteria are read from
while its validation runs are still going (`coachnet report` gives them once they are done).

    scripts/failures-by-stratum.py <experiment dir> [--stage2-steps 200000]

A run counts in the totals only once its last evaluation is at the end of stage 2 (within 1 %
of `--stage2-steps`); each line gives (hard failed, hard episodes, easy failed, easy episodes)
and the mean forward distance (m) at the last checkpoint. Standard library only.
"""

import argparse
import glob
import json
import os


def by_stratum(evaluation):
    episodes = evaluation["episodes"]
    hard = [e for e in episodes if e.get("stratum") == "hard"]
    easy = [e for e in episodes if e.get("stratum") == "easy"]
    return (sum(e["failed"] for e in hard), len(hard), sum(e["failed"] for e in easy), len(easy))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir")
    parser.add_argument("--stage2-steps", type=int, default=200_000)
    args = parser.parse_args()
    totals = {}
    for seed in sorted(glob.glob(os.path.join(args.dir, "seed-*"))):
        for arm in sorted(os.listdir(seed)):
            path = os.path.join(seed, arm, "evaluations.jsonl")
            if arm == "stage1" or not os.path.exists(path):
                continue
            evaluations = [json.loads(line) for line in open(path) if line.strip()]
            first, last = evaluations[0], evaluations[-1]
            if last["env_steps"] < 0.99 * args.stage2_steps:
                continue
            start, end = by_stratum(first), by_stratum(last)
            print(f"{os.path.basename(seed)} {arm}: start {start}, end at {last['env_steps']} "
                  f"{end}, distance {last['eval']['mean_forward_distance']:.2f} m")
            total = totals.setdefault(arm, [0, 0, 0, 0, 0, 0])
            for k in range(4):
                total[k] += end[k]
            total[4] += start[0] + start[2]
            total[5] += 1
    for arm, t in totals.items():
        failed = t[0] + t[2]
        share = t[0] / failed if failed else float("nan")
        print(f"total {arm} over {t[5]} seeds: hard {t[0]}/{t[1]}, easy {t[2]}/{t[3]} at the end "
              f"({share:.2f} of the failures hard), {t[4]} failures at the start")


if __name__ == "__main__":
    main()
