#!/usr/bin/env bash
#SBATCH --job-name=find-scans
#SBATCH --array=0-99
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=04:00:00
#SBATCH --output=find-scans-%A_%a.log
#
# One task of a Slurm job array over a list of raw foot scans: each scan is sliced into the
# canonical frame (find-slice), fitted with a FIND model (find-fit scan: registration, then
# the codes) and measured (find-measure on the fitted mesh). Task K of N takes the scans on
# lines K, K+N, K+2N, … of the list, so any array size splits any list; a scan whose
# measurements exist is skipped, so a re-run after a time-out or a failure does only what is
# left. One failing scan does not stop the others: it is named in the log and the task
# exits 1 at the end.
#
#   sbatch --array=0-99 scripts/slurm/find-scans.sbatch scans.txt OUT MODEL TEMPLATE
#
# scans.txt: one scan path per line (OBJ, PLY or STL; metres, or set SLICE_FLAGS='--units mm').
# OUT/sliced/NAME.ply, OUT/fits/NAME/ (find-fit's outputs), OUT/measurements/NAME.json.
# Environment: BIN (the folder of the find tools; default: the ones on PATH), SLICE_FLAGS,
# FIT_FLAGS (e.g. '--steps 300'), MEASURE_FLAGS, DRY_RUN=1 (print the commands, run none).
# Without Slurm (one box, or a check): SLURM_ARRAY_TASK_ID=0 SLURM_ARRAY_TASK_COUNT=1 bash
# scripts/slurm/find-scans.sbatch … runs the whole list here. Timings and the 10,000-scan
# projection: docs/scale-out.md.
set -euo pipefail

if [ $# -ne 4 ]; then
    echo "usage: find-scans.sbatch SCANS.txt OUT MODEL TEMPLATE" >&2
    exit 2
fi
list=$1 out=$2 model=$3 template=$4
task=${SLURM_ARRAY_TASK_ID:-0}
count=${SLURM_ARRAY_TASK_COUNT:-1}
tool() { if [ -n "${BIN:-}" ]; then echo "$BIN/$1"; else echo "$1"; fi; }
# The tools use as many threads as the task has cores.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-${RAYON_NUM_THREADS:-1}}
run() {
    if [ "${DRY_RUN:-0}" = 1 ]; then
        printf '%q ' "$@"
        echo
    else
        "$@"
    fi
}
for f in "$list" "$template"; do
    [ -f "$f" ] || { echo "find-scans: $f: no such file" >&2; exit 1; }
done
[ -d "$model" ] || { echo "find-scans: $model: no such model folder" >&2; exit 1; }
if [ "${DRY_RUN:-0}" != 1 ]; then
    mkdir -p "$out/sliced" "$out/fits" "$out/measurements"
fi

n=-1 done=0 skipped=0 failed=()
started=$(date +%s)
while IFS= read -r scan || [ -n "$scan" ]; do
    [ -z "$scan" ] && continue
    n=$((n + 1))
    [ $((n % count)) -eq "$task" ] || continue
    name=$(basename "${scan%.*}")
    measured=$out/measurements/$name.json
    if [ -f "$measured" ]; then
        skipped=$((skipped + 1))
        continue
    fi
    # shellcheck disable=SC2086 # the *_FLAGS are word lists
    if run "$(tool find-slice)" "$scan" -o "$out/sliced/$name.ply" --quiet ${SLICE_FLAGS:-} &&
        run "$(tool find-fit)" scan --model "$model" --template "$template" --scan "$out/sliced/$name.ply" \
            -o "$out/fits/$name" --force --quiet ${FIT_FLAGS:-} &&
        if [ "${DRY_RUN:-0}" = 1 ]; then
            run "$(tool find-measure)" "$out/fits/$name/fit-canonical.ply" --frame canonical --json ${MEASURE_FLAGS:-}
        else
            "$(tool find-measure)" "$out/fits/$name/fit-canonical.ply" --frame canonical --json ${MEASURE_FLAGS:-} > "$measured.tmp" &&
                mv "$measured.tmp" "$measured"
        fi; then
        done=$((done + 1))
    else
        rm -f "$measured.tmp"
        failed+=("$scan")
        echo "find-scans: $scan failed (task $task)" >&2
    fi
done < "$list"
echo "find-scans: task $task of $count: $done scans done, $skipped already done, ${#failed[@]} failed in $(($(date +%s) - started)) s" >&2
if [ ${#failed[@]} -gt 0 ]; then
    printf 'find-scans: failed: %s\n' "${failed[@]}" >&2
    exit 1
fi
