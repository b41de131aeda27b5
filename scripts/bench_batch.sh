#!/usr/bin/env bash
# A batch of 100 find-synth scans (25 of each scanner convention, placed anywhere, 20,000
# faces) through `make -k -j2 slice fit-scans` at the defaults, timed as a whole: what
# docs/benchmarks.md reports as "A batch of 100 scans". Usage: scripts/bench_batch.sh WORK
# (the release tools built; the official network imported as out/real-scans/demo-model by
# `make real-scans-study`, or MODEL=...).
set -euo pipefail
work=${1:?usage: scripts/bench_batch.sh WORK}
model=${MODEL:-out/real-scans/demo-model}
template=${TEMPLATE:-../shared/data/find-template/template.obj}
rm -rf "$work"; mkdir -p "$work/raw" "$work/scans"
for s in shin standing standing-closed flat-cut; do
  target/release/find-synth -o "$work/raw/$s" --subjects 25 --scans-per-subject 1 --faces 20000 \
    --scanner "$s" --placement any --seed 7 -q
  # One flat folder, each scan's OBJ, MTL and texture renamed together.
  for d in "$work/raw/$s"/*/A; do
    b=$(basename "$d"/*.obj .obj); n=$s-$b
    sed "s/^mtllib .*/mtllib $n.mtl/" "$d/$b.obj" > "$work/scans/$n.obj"
    sed "s/$b.png/$n.png/" "$d/$b.mtl" > "$work/scans/$n.mtl"
    cp "$d/$b.png" "$work/scans/$n.png"
  done
done
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
start=$(date +%s)
make -k -j2 slice fit-scans SCANS_IN="$work/scans" SCANS_OUT="$work/sliced" SCANFITS_OUT="$work/fits" \
  MODEL="$model" FIT_TEMPLATE="$template" > "$work/make.log" 2>&1 || true
end=$(date +%s)
echo "wall: $((end - start)) s"
echo "sliced: $(ls "$work"/sliced/*.ply 2>/dev/null | wc -l) of 100"
echo "fitted and measured: $(ls "$work"/fits/*/measurements.json 2>/dev/null | wc -l) of 100"
echo "refused:"; grep -E '^find-(slice|fit|measure):' "$work/make.log" | sed 's/;.*//' || true
