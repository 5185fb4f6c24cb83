#!/usr/bin/env python3
"""How well generic readers rank the episodes of one agent version, fitted to that version's own
episodes: the yardstick beside CoachNet's within-version AUC and the scenario's AUC ceiling.

Inputs are what coachnet writes:
  episodes  `coachnet predictability --checkpoint V --seeds A..B --repeats K --episodes V.jsonl`
            (its V.json beside it, for the ceiling), one file per agent version;
  scenarios `coachnet scenarios --config <the run's config.toml> --seeds A..B > scenarios.jsonl`.

Each reader is scikit-learn's HistGradientBoostingClassifier (200 iterations, 15 leaves) on one
feature set: `scenario` (the exact draws: hard flag, every block's start, length and height, the
joint offsets, and any pushes, initial velocity and dynamics), `scan` (the first step's height
scan, `--scan`), `prefix` (every state of the prefix). Scores are out of fold: 5 folds of whole
scenarios, so a scenario's repeats are never on both sides. Totals weight each version by its
(failed, successful) pairs, as coachnet's reports do. With terrain, each version's failure rate
on easy and on hard scenarios comes first, and the AUC of the hard flag alone.

`--curve` instead holds out 200 scenarios of each file and fits on n of the others, n from 80
up, three draws each: how the AUC grows with the scenarios a reader learns from.
"""
import argparse
import json
import os

import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import GroupKFold


def scenario_features(record):
    features = list(record["joint_offsets"])
    terrain = record.get("terrain")
    if terrain is not None:
        features.append(float(terrain["hard"]))
        for block in terrain["blocks"]:
            features += [block["start"], block["length"], block["height"]]
    for push in record.get("pushes", []):
        features += [push["step"], *push["impulse"]]
    features += list(record["torso_velocity"])
    dynamics = record["dynamics"]
    features += [dynamics["mass"], dynamics["friction"], dynamics["strength"]]
    return features


def reader(seed):
    return HistGradientBoostingClassifier(max_iter=200, max_leaf_nodes=15, random_state=seed)


def out_of_fold_auc(x, y, groups):
    p = np.zeros(len(y))
    for train, test in GroupKFold(5).split(x, y, groups):
        if y[train].min() == y[train].max():
            return None
        p[test] = reader(0).fit(x[train], y[train]).predict_proba(x[test])[:, 1]
    return roc_auc_score(y, p)


def load(path, scenarios, scan):
    episodes = [json.loads(line) for line in open(path)]
    missing = {e["seed"] for e in episodes} - scenarios.keys()
    if missing:
        raise SystemExit(f"{path}: scenario seeds {sorted(missing)[:5]} are not in --scenarios")
    y = np.array([e["failed"] for e in episodes], dtype=int)
    groups = np.array([e["seed"] for e in episodes])
    sets = {
        "scenario": np.array([scenarios[e["seed"]] for e in episodes]),
        "scan": np.array([e["prefix"][0][scan] for e in episodes]),
        "prefix": np.array([np.ravel(e["prefix"]) for e in episodes]),
    }
    return y, groups, sets


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("episodes", nargs="+", help="predictability --episodes files, one per agent version")
    parser.add_argument("--scenarios", required=True, help="coachnet scenarios output covering their seeds")
    parser.add_argument("--scan", default="15:27", help="the height scan's entries in a state (hopper-terrain: 15:27)")
    parser.add_argument("--curve", action="store_true", help="AUC against the number of training scenarios")
    args = parser.parse_args()
    lo, hi = (int(v) for v in args.scan.split(":"))
    scan = slice(lo, hi)
    scenarios = {}
    hard_of = {}
    for line in open(args.scenarios):
        record = json.loads(line)
        scenarios[record["seed"]] = scenario_features(record)
        if record.get("terrain") is not None:
            hard_of[record["seed"]] = record["terrain"]["hard"]
    totals = {}
    for path in args.episodes:
        y, groups, sets = load(path, scenarios, scan)
        name = os.path.basename(path)
        if y.min() == y.max():
            print(f"{name}: one outcome only, skipped")
            continue
        summary = os.path.splitext(path)[0] + ".json"
        ceiling = json.load(open(summary))["scenario_auc_ceiling"] if os.path.exists(summary) else None
        head = f"{name}: {len(y)} episodes, failure rate {y.mean():.3f}"
        if ceiling is not None:
            head += f", ceiling {ceiling:.3f}"
        if args.curve:
            print(head)
            rng = np.random.default_rng(0)
            seeds = np.unique(groups)
            held = set(rng.choice(seeds, 200, replace=False).tolist())
            test = np.array([s in held for s in groups])
            pool = np.array([s for s in seeds if s not in held])
            n = 80
            while n <= len(pool):
                cells = []
                for feature, x in sets.items():
                    aucs = []
                    for draw in range(3):
                        chosen = set(rng.choice(pool, n, replace=False).tolist())
                        train = np.array([s in chosen for s in groups])
                        model = reader(draw).fit(x[train], y[train])
                        aucs.append(roc_auc_score(y[test], model.predict_proba(x[test])[:, 1]))
                    cells.append(f"{feature} {np.mean(aucs):.3f}")
                print(f"  {n:5d} training scenarios: " + ", ".join(cells), flush=True)
                n *= 2
            continue
        hard = np.array([hard_of.get(s) for s in groups])
        if all(h is not None for h in hard) and len(set(hard)) == 2:
            hard = hard.astype(bool)
            head += (
                f", failing {y[~hard].mean():.3f} of easy and {y[hard].mean():.3f} of hard"
                f" terrain (the hard flag alone: AUC {roc_auc_score(y, hard):.3f})"
            )
        weight = int(y.sum()) * int(len(y) - y.sum())
        cells = {"ceiling": ceiling} if ceiling is not None else {}
        for feature, x in sets.items():
            cells[feature] = out_of_fold_auc(x, y, groups)
        print(head + ": " + ", ".join(f"{k} {v:.3f}" for k, v in cells.items() if k != "ceiling" and v is not None), flush=True)
        for k, v in cells.items():
            if v is not None:
                total = totals.setdefault(k, [0.0, 0])
                total[0] += v * weight
                total[1] += weight
    if totals:
        print("weighted by pairs: " + ", ".join(f"{k} {t[0] / t[1]:.3f}" for k, t in totals.items()))


if __name__ == "__main__":
    main()
