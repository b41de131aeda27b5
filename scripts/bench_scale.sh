#!/usr/bin/env bash
# Throughput of slice + fit scan + measure at the defaults, four ways on this machine, over
# the same raw scans (find-synth, 100K faces, textured, shin-open, placed anywhere): `make -j2
# slice fit-scans`, GNU parallel running two tasks side by side (one thread each), and the
# Slurm job array (scripts/slurm/find-scans.sbatch on the one-node cluster of
# scripts/slurm/local-cluster.sh) with 2 cores a task (one at a time) and with 1 (two side by
# side). Prints each way's wall time and scans per hour per core; docs/scale-out.md has the
# table.
#
#   scripts/bench_scale.sh WORK [SCANS]    (`make bench-scale`; the release tools built, the
#                                          official network imported as MODEL)
set -euo pipefail
work=${1:?usage: scripts/bench_scale.sh WORK [SCANS]}
n=${2:-8}
model=${MODEL:-out/real-scans/demo-model}
template=${TEMPLATE:-../shared/data/find-template/template.obj}
bin=$(pwd)/target/release
cores=$(nproc)
[ -d "$model" ] || { echo "bench-scale: no model folder $model (make real-scans-study imports it, or MODEL=...)" >&2; exit 1; }
# Absolute: the array's tasks run in the log folder.
model=$(cd "$model" && pwd)
template=$(realpath "$template")
rm -rf "$work"
mkdir -p "$work/raw" "$work/scans"
work=$(cd "$work" && pwd)
"$bin/find-synth" -o "$work/raw" --subjects "$n" --scans-per-subject 1 --faces 100000 \
    --scanner shin --placement any --seed 5 -q
for d in "$work/raw"/*/A; do
    b=$(basename "$d"/*.obj .obj)
    cp "$d/$b.obj" "$d/$b.mtl" "$d/$b.png" "$work/scans/"
done
ls "$work"/scans/*.obj > "$work/scans.txt"
faces=$(grep -c '^f ' "$(head -n 1 "$work/scans.txt")")
echo "# $(date -u '+%Y-%m-%d %H:%M') UTC, $(uname -m), $cores cores, load $(cut -d' ' -f1 /proc/loadavg) at the start"
echo "# $n scans from find-synth (shin-open, textured, $faces faces the first), the defaults; model $model, template $template"
rate() { awk -v n="$n" -v s="$1" -v c="$cores" 'BEGIN { printf "%.0f", n * 3600 / s / c }'; }
report() { echo "| $1 | $2 s | $(rate "$2") |"; }
echo "| way | wall | scans per hour per core |"
echo "|---|---:|---:|"

start=$(date +%s.%N)
make -k -j2 slice fit-scans BIN="$bin" SCANS_IN="$work/scans" SCANS_OUT="$work/make/sliced" \
    SCANFITS_OUT="$work/make/fits" MODEL="$model" FIT_TEMPLATE="$template" > "$work/make.log" 2>&1 || true
end=$(date +%s.%N)
report "make -j2 slice fit-scans" "$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')"

start=$(date +%s.%N)
seq 0 1 | RAYON_NUM_THREADS=1 BIN="$bin" parallel -j2 SLURM_ARRAY_TASK_ID={} SLURM_ARRAY_TASK_COUNT=2 \
    bash scripts/slurm/find-scans.sbatch "$work/scans.txt" "$work/parallel" "$model" "$template" \
    > "$work/parallel.log" 2>&1 || true
end=$(date +%s.%N)
report "GNU parallel, 2 tasks side by side, one thread each" "$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')"

conf=$(bash scripts/slurm/local-cluster.sh start "$work/cluster")
trap 'bash scripts/slurm/local-cluster.sh stop "$work/cluster"' EXIT
# The array with 2 cores a task (one task at a time on this 2-core node), then 1 (two side
# by side).
array() {
    local out=$1 logs=$2
    shift 2
    mkdir -p "$logs"
    start=$(date +%s.%N)
    job=$(SLURM_CONF=$conf BIN="$bin" sbatch --parsable --array=0-3 --chdir="$logs" "$@" \
        scripts/slurm/find-scans.sbatch "$work/scans.txt" "$out" "$model" "$template")
    while [ -n "$(SLURM_CONF=$conf squeue -h -j "$job" 2> /dev/null)" ]; do sleep 0.5; done
    end=$(date +%s.%N)
    awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }'
}
report "Slurm array of 4 tasks, --cpus-per-task=2 (one at a time on this node)" \
    "$(array "$work/slurm" "$work/logs" --cpus-per-task=2)"
report "Slurm array of 4 tasks, --cpus-per-task=1 (the script's default: two side by side)" \
    "$(array "$work/slurm-1" "$work/logs-1" --cpus-per-task=1)"
for way in make/fits parallel/measurements slurm/measurements slurm-1/measurements; do
    echo "# $way: $(find "$work/$way" -name '*.json' -path '*measure*' | wc -l) of $n measured"
done
echo "# load $(cut -d' ' -f1 /proc/loadavg) at the end"
