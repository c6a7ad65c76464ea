#!/usr/bin/env bash
# A `genu sensitivity` study as a Slurm job array: task K of N computes
# shard K/N (an independent part of the sample plan), and a job that
# depends on the whole array merges the parts into the files of the
# unsharded study (byte for byte the same as one `genu sensitivity` run).
#
# Submit from the repository root, after `cargo build --release`:
#
#   TRIAL=trials/synthetic_lunges STUDY_TRIAL=lunge_90 SAMPLES=2000 SHARDS=50 \
#     scripts/sensitivity_slurm.sh
#
# Variables (defaults in brackets): TRIAL (trial folder) [trials/
# synthetic_lunges], STUDY_TRIAL (its dynamic trial) [lunge_90], SAMPLES
# (FDK runs) [1000], SEED [1], SHARDS [20], PARAMETERS (parameter file)
# [the embedded default], OUT [results/sensitivity/$STUDY_TRIAL],
# CPUS (threads per task) [4], TIME (per task) [12:00:00], EXTRA (more
# `genu sensitivity` options, e.g. "--plan latin-hypercube").
# Each part goes to $OUT.parts/shard_K (its Slurm log beside it); the merge
# writes $OUT. A failed
# task can be resubmitted alone (`sbatch --array=K ...`): its part is
# replaced as a whole, and the merge refuses a missing or incomplete part.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="$(pwd)/${CARGO_TARGET_DIR:-target}/release/genu"
TRIAL=${TRIAL:-trials/synthetic_lunges}
STUDY_TRIAL=${STUDY_TRIAL:-lunge_90}
SAMPLES=${SAMPLES:-1000}
SEED=${SEED:-1}
SHARDS=${SHARDS:-20}
OUT=${OUT:-results/sensitivity/$STUDY_TRIAL}
CPUS=${CPUS:-4}
TIME=${TIME:-12:00:00}
EXTRA=${EXTRA:-}
params=()
if [ -n "${PARAMETERS:-}" ]; then params=(--parameters "$PARAMETERS"); fi
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first" >&2; exit 1; }
mkdir -p "$OUT.parts"

# shellcheck disable=SC2086 # EXTRA is a list of options.
array=$(sbatch --parsable --job-name="genu-sens" --array="1-$SHARDS" \
  --cpus-per-task="$CPUS" --time="$TIME" --output="$OUT.parts/slurm-%A_%a.log" \
  --wrap="\"$bin\" sensitivity \"$TRIAL\" --trial \"$STUDY_TRIAL\" --samples $SAMPLES --seed $SEED ${params[*]} $EXTRA --threads $CPUS --shard \$SLURM_ARRAY_TASK_ID/$SHARDS --out \"$OUT.parts/shard_\$SLURM_ARRAY_TASK_ID\"")
echo "submitted array $array ($SHARDS shards of $SAMPLES samples)"

parts=$(for k in $(seq 1 "$SHARDS"); do printf '"%s" ' "$OUT.parts/shard_$k"; done)
merge=$(sbatch --parsable --job-name="genu-sens-merge" --dependency="afterok:$array" \
  --cpus-per-task=1 --time=01:00:00 --output="$OUT.parts/slurm-merge-%j.log" \
  --wrap="\"$bin\" sensitivity merge $parts --out \"$OUT\"")
echo "submitted merge $merge (after the array): $OUT"
