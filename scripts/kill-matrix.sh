#!/usr/bin/env bash
# kill -9 at many points of a run, then the same command: the figures must be the uninterrupted
# run's. For the smoke experiment with --jobs 1 and --jobs 2, killed in stage 1, in stage 2, in
# a checkpoint's evaluation and in the report; and for `train`, killed after an update, after a
# resume point and at fixed moments. Each comparison is `coachnet report --same-as` (every figure
# but timing) or the run's metrics and summary without their wall-clock keys.
#
# Usage: scripts/kill-matrix.sh [coachnet binary]  (default: $COACHNET_BIN, then target/release)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-${COACHNET_BIN:-${CARGO_TARGET_DIR:-target}/release/coachnet}}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

experiment() { # experiment <out> <jobs>
    "$bin" experiment --config smoke --seeds 1,2 --quiet --jobs "$2" --out "$1" >/dev/null 2>&1
}

# Waits until `test_cmd` holds (a file, a number of lines), then kills process $1 with SIGKILL.
kill_when() {
    local pid=$1 what=$2
    shift 2
    local start=$SECONDS
    until "$@"; do
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "the run ended before $what; the kill point was missed" >&2
            return 1
        fi
        if ((SECONDS - start > 300)); then
            echo "waited 300 s for $what" >&2
            return 1
        fi
        sleep 0.02
    done
    kill -9 "$pid"
    wait "$pid" 2>/dev/null || true
}

lines_at_least() { [ -f "$1" ] && [ "$(wc -l <"$1")" -ge "$2" ]; }

# Whether a `coachnet job <out> ...` process is still running (read from /proc).
jobs_running() {
    python3 - "$1" <<'PY'
import os, sys
out = sys.argv[1]
for pid in filter(str.isdigit, os.listdir("/proc")):
    try:
        args = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        continue
    if state != "Z" and b"job" in args and out.encode() in args:
        sys.exit(0)
sys.exit(1)
PY
}

echo "== reference experiment"
experiment "$work/reference" 1

fail=0
for jobs in 1 2; do
    for point in stage1 stage2 evaluation report; do
        out="$work/killed-$jobs-$point"
        "$bin" experiment --config smoke --seeds 1,2 --quiet --jobs "$jobs" --out "$out" >/dev/null 2>&1 &
        pid=$!
        case $point in
        stage1) kill_when $pid "stage 1's third update" lines_at_least "$out/seed-1/stage1/metrics.jsonl" 3 ;;
        stage2) kill_when $pid "stage 2's first update" lines_at_least "$out/seed-1/adv/metrics.jsonl" 1 ;;
        evaluation) kill_when $pid "a checkpoint's evaluation" lines_at_least "$out/seed-1/vmc/evaluations.jsonl" 2 ;;
        report) kill_when $pid "the report job" test -f "$out/jobs/learnability-seed-2.done.json" ;;
        esac
        # With the parent killed, its jobs die with it: none may still write.
        sleep 0.5
        if jobs_running "$out"; then
            echo "FAIL --jobs $jobs, $point: a job of the killed experiment still runs" >&2
            fail=1
        fi
        experiment "$out" "$jobs"
        if "$bin" report "$out" --same-as "$work/reference" >/dev/null 2>&1; then
            echo "ok   --jobs $jobs, killed in $point: the figures of the uninterrupted run"
        else
            echo "FAIL --jobs $jobs, killed in $point: the figures differ" >&2
            "$bin" report "$out" --same-as "$work/reference" 2>&1 | tail -2 >&2 || true
            fail=1
        fi
    done
done

# `train`: killed after an update, right after a resume point, and at fixed moments of its run.
strip() { # a run's metrics and summary without their wall-clock figures
    python3 - "$1" <<'PY'
import json, sys
run = sys.argv[1]
timing = ("time/", "charts/sps")
wall = {"wall_seconds", "cpu_seconds", "env_steps_per_second", "evaluation_seconds",
        "stage_seconds", "time_breakdown"}
for line in open(f"{run}/metrics.jsonl"):
    row = {k: v for k, v in json.loads(line).items() if not k.startswith(timing)}
    print(json.dumps(row, sort_keys=True))
summary = {k: v for k, v in json.load(open(f"{run}/summary.json")).items() if k not in wall}
print(json.dumps(summary, sort_keys=True))
PY
}
train_args=(train --config smoke --quiet --set total_steps=16384 --set checkpoint.every_steps=1024)
"$bin" "${train_args[@]}" --out "$work/train-reference" >/dev/null 2>&1
for point in update resume 0.1 0.2 0.3 0.45; do
    out="$work/train-$point"
    "$bin" "${train_args[@]}" --out "$out" >/dev/null 2>&1 &
    pid=$!
    case $point in
    update) kill_when $pid "the fifth update" lines_at_least "$out/metrics.jsonl" 5 ;;
    resume) kill_when $pid "a resume point" test -f "$out/resume/state.cbor" ;;
    *)
        sleep "$point"
        if ! kill -9 $pid 2>/dev/null; then
            echo "skip train, killed at ${point} s: it had finished" >&2
            wait $pid || true
            continue
        fi
        wait $pid 2>/dev/null || true
        ;;
    esac
    "$bin" "${train_args[@]}" --out "$out" >/dev/null 2>&1 || {
        # Killed before its first resume point: the run says so and starts over.
        rm -r "$out"
        "$bin" "${train_args[@]}" --out "$out" >/dev/null 2>&1
    }
    if [ "$(strip "$out")" == "$(strip "$work/train-reference")" ]; then
        echo "ok   train, killed at $point: the metrics and summary of the uninterrupted run"
    else
        echo "FAIL train, killed at $point: the run differs" >&2
        fail=1
    fi
done
exit $fail
