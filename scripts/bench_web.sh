#!/usr/bin/env bash
# The browser viewer's speed (make bench-web): the official network's page at the demo's
# 1,002-vertex template and at a 10,002-vertex resampling of it, each served by find-view
# serve and driven by headless Chromium (web/test/browser.mjs: a 4-s drag of the first shape
# slider, then shorter pose and texture drags, moves every 8 ms); the page's updates a
# second and its workers' network time, beside the same update natively in-process
# (web/examples/native_updates.rs, 1 and 2 threads) and `find-train sample` as a whole
# process. Needs the page (make web-page), the release tools and ../shared/data.
#
#   scripts/bench_web.sh OUT [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: bench_web.sh OUT [RUNS]}
runs=${2:-3}
bin=target/release
data=${FIND_SHARED_DATA:-../shared/data}/find-demo-model
mkdir -p "$out"
[ -f "$out/model/config.json" ] || "$bin/find-train" import-onnx "$data/model.onnx" -t "$data/template.obj" -o "$out/model" -q
[ -f "$out/t10k.obj" ] || "$bin/find-template-resample" "$data/template.obj" --faces 20000 -o "$out/t10k.obj" -q
cargo build --release -q -p find-web --example native_updates --locked
echo "machine: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1); load: $(cut -d' ' -f1-3 /proc/loadavg); $(date -u +%F)"
echo "Chromium: $(chromium --version 2> /dev/null || echo '?'); runs: $runs"
printf '%-9s %-8s %12s %12s %12s %12s %12s %12s\n' vertices drag 'updates/s' 'page ms' 'worker ms' 'native 1t' 'native 2t' 'sample s'
for t in "$data/template.obj" "$out/t10k.obj"; do
    name=$(basename "$t" .obj)
    "$bin/find-view" build --model "$out/model" -t "$t" --page target/web/page -o "$out/site-$name" --force -q
    "$bin/find-view" serve "$out/site-$name" --port 0 -q > "$out/url-$name" &
    server=$!
    sleep 0.5
    url=$(head -1 "$out/url-$name")
    for r in $(seq "$runs"); do
        node web/test/browser.mjs "$url" "$out/run-$name-$r" --drag-ms 4000 > /dev/null
    done
    kill "$server"
    one=$(RAYON_NUM_THREADS=1 target/release/examples/native_updates "$out/site-$name/model")
    two=$(RAYON_NUM_THREADS=2 target/release/examples/native_updates "$out/site-$name/model")
    start=$(date +%s.%N)
    for r in $(seq 5); do "$bin/find-train" sample --model "$out/model" -t "$t" --shape-sigma 1 -o "$out/s.ply" -q; done
    sample=$(echo "($(date +%s.%N) - $start) / 5" | bc -l)
    python3 - "$out" "$name" "$runs" "$one" "$two" "$sample" << 'PY'
import json, statistics as st, sys
out, name, runs, one, two, sample = sys.argv[1], sys.argv[2], int(sys.argv[3]), json.loads(sys.argv[4]), json.loads(sys.argv[5]), float(sys.argv[6])
results = [json.load(open(f"{out}/run-{name}-{r}/result.json")) for r in range(1, runs + 1)]
for r in results:
    assert not r["errors"], r["errors"]
for k, drag in enumerate(["shape", "pose", "texture"]):
    ds = [r["drags"][k] for r in results]
    rate = st.median(d["per_second"] for d in ds)
    page = st.median(x for d in ds for x in d["update_ms"])
    worker = st.median(x for d in ds for x in d["eval_ms"])
    key = "texture_ms" if drag == "texture" else "shape_ms"
    print(f"{one['vertices']:<9} {drag:<8} {rate:12.1f} {page:12.1f} {worker:12.1f} {one[key]:12.2f} {two[key]:12.2f} {sample:12.3f}")
PY
done
echo "updates/s: the page's updates between the first and last of a drag (median of $runs runs); page ms: from"
echo "the slider's change to the drawn frame; worker ms: the slowest worker's network time; native: the same"
echo "library call in-process (one worker's job on all vertices), 1 and 2 threads; sample s: find-train sample"
echo "as a whole process (load, network, PLY), mean of 5."
