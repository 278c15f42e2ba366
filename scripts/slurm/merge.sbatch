#!/bin/bash
# Combines the shards of a sweep.sbatch array into the files of an unsharded run
# (docs/figures.md, "Shards and Slurm"): `nfloc merge OUT/shards/1 ... OUT/shards/N --out MERGED`.
# Submit it with --dependency=afterok:<array job id> --kill-on-invalid-dep=yes so that it runs
# only after every task succeeded and is cancelled (not left pending) when one fails.
#
# Parameters (environment, e.g. through --export=ALL,NAME=VALUE,...):
#   SHARDS  N, the array's task count (required)
#   OUT     the sweep's output folder, relative to the submission directory (default sweep)
#   MERGED  where the merged files go (default OUT/merged)
#   FIGURE  if set, every shard must hold FIGURE.parts.jsonl
#   NFLOC   the nfloc binary (default: `nfloc` on PATH, else target/release/nfloc of the
#           submission directory)
# It fails (non-zero exit) if a shard folder, a shard's parts file or any unit is missing, or if
# the shards were run with different specifications.
#SBATCH --job-name=nfloc-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=nfloc-merge-%j.out
set -euo pipefail

fail() {
	echo "merge.sbatch: error: $*" >&2
	exit 2
}

[[ ${SHARDS:-} =~ ^[1-9][0-9]*$ ]] || fail "set SHARDS to the array's task count N (got '${SHARDS:-}')"
OUT=${OUT:-sweep}
MERGED=${MERGED:-$OUT/merged}
FIGURE=${FIGURE:-}
if [[ -z ${NFLOC:-} ]]; then
	if command -v nfloc >/dev/null; then
		NFLOC=nfloc
	else
		NFLOC=${SLURM_SUBMIT_DIR:-.}/target/release/nfloc
	fi
fi
command -v "$NFLOC" >/dev/null || fail "nfloc binary '$NFLOC' not found: set NFLOC=/path/to/nfloc"

dirs=()
missing=()
for ((i = 1; i <= SHARDS; i++)); do
	d=$OUT/shards/$i
	if [[ ! -d $d || (-n $FIGURE && ! -f $d/$FIGURE.parts.jsonl) ]]; then
		missing+=("$i")
	fi
	dirs+=("$d")
done
if ((${#missing[@]})); then
	fail "shard(s) ${missing[*]} of $SHARDS missing under $OUT/shards${FIGURE:+ (for $FIGURE)}; rerun them with sbatch --array=$(
		IFS=,
		echo "${missing[*]}"
	) --export=ALL,SHARDS=$SHARDS,... scripts/slurm/sweep.sbatch"
fi

echo "merge.sbatch: job ${SLURM_JOB_ID:-?} on $(hostname): $NFLOC merge $OUT/shards/{1..$SHARDS} --out $MERGED"
exec "$NFLOC" merge "${dirs[@]}" --out "$MERGED"
