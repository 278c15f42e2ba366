#!/bin/bash
# One shard of an nfloc figure per array task (docs/figures.md, "Shards and Slurm").
# Task I of an array 1-N runs `nfloc figure FIGURE --shard I/N` into OUT/shards/I; after the
# whole array has succeeded, merge.sbatch combines OUT/shards/1..N into OUT/merged.
#
#   A=$(sbatch --parsable --array=1-16 --export=ALL,FIGURE=rmse-vs-snr,TRIALS=5000,OUT=sweep \
#         scripts/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$A --kill-on-invalid-dep=yes \
#         --export=ALL,OUT=sweep,SHARDS=16 scripts/slurm/merge.sbatch
#
# Parameters (environment, e.g. through --export=ALL,NAME=VALUE,...):
#   FIGURE  figure name (default rmse-vs-snr; `nfloc figure --help` lists them)
#   TRIALS  trials per point (default: nfloc's, 500, or 20 with QUICK=1)
#   QUICK   1 for the figure's quick variant (default 0)
#   SEED    seed of every trial stream (default 1)
#   CONFIG  TOML scenario file (default: Table I)
#   OUT     output folder, relative to the submission directory (default sweep)
#   NFLOC   the nfloc binary (default: `nfloc` on PATH, else target/release/nfloc of the
#           submission directory)
#   SHARDS  N, only to rerun some shards of an earlier array: --array=2,7 --export=ALL,SHARDS=16,...
#           (default: the array's task count; the array must then be 1-N)
# The array range and the resources below are defaults: options on the sbatch command line win.
# --resume makes a requeued or resubmitted task continue from its finished units; the CSV does
# not change by a byte.
#SBATCH --job-name=nfloc-sweep
#SBATCH --array=1-16
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=nfloc-sweep-%A_%a.out
set -euo pipefail

fail() {
	echo "sweep.sbatch: error: $*" >&2
	exit 2
}

FIGURE=${FIGURE:-rmse-vs-snr}
TRIALS=${TRIALS:-}
QUICK=${QUICK:-0}
SEED=${SEED:-1}
CONFIG=${CONFIG:-}
OUT=${OUT:-sweep}
if [[ -z ${NFLOC:-} ]]; then
	if command -v nfloc >/dev/null; then
		NFLOC=nfloc
	else
		NFLOC=${SLURM_SUBMIT_DIR:-.}/target/release/nfloc
	fi
fi
command -v "$NFLOC" >/dev/null || fail "nfloc binary '$NFLOC' not found: set NFLOC=/path/to/nfloc (cargo build --release -p nfloc-cli builds target/release/nfloc)"

[[ -n ${SLURM_ARRAY_TASK_ID:-} ]] || fail "not an array task: submit with sbatch --array=1-N"
I=$SLURM_ARRAY_TASK_ID
if [[ -n ${SHARDS:-} ]]; then
	N=$SHARDS
else
	N=${SLURM_ARRAY_TASK_COUNT:?}
	if [[ ${SLURM_ARRAY_TASK_MIN:-} != 1 || ${SLURM_ARRAY_TASK_MAX:-} != "$N" ]]; then
		fail "the array must be 1-N with step 1 (it is ${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?} with $N tasks); to rerun some shards of N set SHARDS=N"
	fi
fi
if ! [[ $N =~ ^[1-9][0-9]*$ && $I =~ ^[1-9][0-9]*$ ]] || ((I > N)); then
	fail "shard $I/$N is not I/N with 1 <= I <= N"
fi

args=(figure "$FIGURE" --shard "$I/$N" --out "$OUT/shards/$I" --resume --seed "$SEED"
	--threads "${SLURM_CPUS_PER_TASK:-1}")
[[ -z $TRIALS ]] || args+=(--trials "$TRIALS")
case $QUICK in
0) ;;
1) args+=(--quick) ;;
*) fail "QUICK must be 0 or 1, not '$QUICK'" ;;
esac
[[ -z $CONFIG ]] || args+=(--config "$CONFIG")

echo "sweep.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_$I on $(hostname): $NFLOC ${args[*]}"
exec "$NFLOC" "${args[@]}"
