#!/usr/bin/env bash
# The smoke experiment through Slurm: starts a single-node cluster on this machine, writes the
# plan and its job arrays with `coachnet slurm`, submits them with the written script, waits,
# and checks that the cluster's report has the figures of the same experiment run locally.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin="${COACHNET_BIN:-${CARGO_TARGET_DIR:-target}/release/coachnet}"
bin=$(realpath "$bin")

scripts/slurm/start-cluster.sh

work=$(mktemp -d /tmp/coachnet-slurm.XXXXXX)
trap 'rm -rf "$work"' EXIT
cluster="$work/cluster"
echo "== the plan and its job arrays"
"$bin" experiment --config smoke --seeds 1,2 --plan --out "$cluster" --quiet
"$bin" slurm "$cluster" --cpus-per-task 1 --mem 2G --time 0:30:00 >/dev/null
last=$(bash "$cluster/slurm/submit.sh")
echo "== waiting for the report job $last"
for _ in $(seq 1 900); do
    if [ -z "$(squeue -h -j "$last" 2>/dev/null)" ]; then break; fi
    sleep 1
done
if [ ! -f "$cluster/jobs/report.done.json" ]; then
    echo "the report job did not finish; squeue:" >&2
    squeue >&2 || true
    tail -n 30 "$cluster"/jobs/*.log >&2 || true
    exit 1
fi
echo "== the same experiment locally"
"$bin" experiment --config smoke --seeds 1,2 --out "$work/local" --quiet >/dev/null 2>&1
"$bin" report "$cluster" --same-as "$work/local" >/dev/null
echo "the cluster's report has the local run's figures"
