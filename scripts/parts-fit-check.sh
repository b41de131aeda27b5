#!/bin/bash
# The Sil vs Sil + CE vs Sil + perceptual comparison of docs/find-parts.md, on one target:
# the demo network's foot at shape sigma (1.5, -1, 0.5), pose example 7, texture +1 sigma,
# seen from NVIEWS random 128^2 views (seed SEED), fitted from the identity.
# usage: scripts/parts-fit-check.sh MODEL TEMPLATE PARTS NVIEWS SEED OUT
set -euo pipefail
B=${FIND_BIN:-target/release}
M=$1; T=$2; P=$3; NV=$4; S=$5; W=$6
mkdir -p "$W"
"$B/find-train" sample --model "$M" -t "$T" --shape-sigma 1.5,-1,0.5 --pose-example 7 --texture-sigma 1 -q -o "$W/truth.ply"
"$B/find-render" "$W/truth.ply" --views "$NV" --view-set random --seed "$S" --size 128 --mode silhouette -q \
    --write-cameras "$W/cams.json" -o "$W/masks"
"$B/find-render" "$W/truth.ply" --cameras "$W/cams.json" --mode rgb -q -o "$W/rgb"
fit() { "$B/find-fit" images --model "$M" -t "$T" --cameras "$W/cams.json" --masks "$W/masks" --identity -q --force "$@"; }
fit -o "$W/sil"
fit --images "$W/rgb" --weight-rgb 0 --parts "$P" -o "$W/ce"
fit --images "$W/rgb" --weight-rgb 0 --parts "$P" --perceptual --weight-parts 0 -o "$W/perceptual"
for f in sil ce perceptual; do
    printf '%s ' "$f"
    "$B/find-eval" "$W/$f/fit.ply" "$W/truth.ply" --views 0 --json | python3 -c "import json,sys; print(round(json.load(sys.stdin)['chamfer_mm'], 3), 'mm')"
done
