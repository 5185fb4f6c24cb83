#!/usr/bin/env python3
"""The keep rule's sensitivity table from experiment directories, one per setting.

    scripts/sensitivity-table.py "mu ramp 1.0=runs/base" "mu ramp 0.5=runs/ramp50" ...

Each argument is `LABEL=DIR`, DIR an experiment directory whose report has been written
(`DIR/report/summary.json`). For each, at the last checkpoint every arm shares, prints ADV / VMC
and oracle / VMC (seed-paired ratios of held-out failure rates, with the report's 95 %
intervals), the share of the oracle's reduction that ADV captures, and the seeds behind them, as
one Markdown row. A figure an experiment does not hold (an arm it did not run) is a dash.
"""

import json
import sys


def interval(figure):
    """`estimate [low, high]` of one of the report's interval objects, or a dash."""
    if not figure or figure.get("estimate") is None:
        return "–"
    return f"{figure['estimate']:.2f} [{figure['low']:.2f}, {figure['high']:.2f}]"


def flatten(items):
    """The report's comparisons, whether listed flat or by checkpoint."""
    for item in items:
        if isinstance(item, list):
            yield from flatten(item)
        else:
            yield item


def last_comparison(summary, arm):
    """The arm's comparison with VMC at the last checkpoint it has, or None."""
    rows = [c for c in flatten(summary.get("comparisons", [])) if c["arm"] == arm]
    return max(rows, key=lambda c: c["env_steps"]) if rows else None


def row(label, directory):
    with open(f"{directory}/report/summary.json") as f:
        summary = json.load(f)
    adv = last_comparison(summary, "adv")
    oracle = last_comparison(summary, "oracle")
    share = summary.get("adv_share_of_oracle_reduction")
    seeds = len(summary.get("seeds", []))
    steps = (adv or oracle or {}).get("env_steps", "–")
    return (
        f"| {label} | {interval((adv or {}).get('failure_ratio'))} | "
        f"{interval((oracle or {}).get('failure_ratio'))} | {interval(share)} | "
        f"{seeds} | {steps} |"
    )


def main(args):
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    print("| setting | ADV / VMC | oracle / VMC | ADV's share of the oracle's reduction | seeds | stage-2 steps |")
    print("|---|---|---|---|---|---|")
    for arg in args:
        label, directory = arg.split("=", 1)
        print(row(label, directory))


if __name__ == "__main__":
    main(sys.argv[1:])
