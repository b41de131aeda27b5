# find: build, test, demo, benchmarks, and pattern rules for resampling templates.
#
#   make demo     the main job end to end on built-in data: procedural foot → resolutions,
#                 a raw scan sliced and registered, then make data and make train-demo
#   make test     everything CI runs: fmt and clippy, docs, the Python venv for the
#                 comparison tests and the reader corpus (make corpus), then cargo test
#   make train-demo  trains a small FIND model on out/data/sliced (make data), fits it back to
#                 5 silhouettes of a foot it samples (find-fit images), and samples
#                 meshes at two template resolutions
#   make bench    our tools side by side with pymeshlab, trimesh and scipy, with ratios;
#                 then the renderer's timings and the FIND network against PyTorch
#   make bench-model  the FIND network in candle and in PyTorch (CPU, 2 threads), with ratios
#   make paper    the paper's Tables 1-3 on a find-synth dataset (scripts/paper.py): FIND and PCA
#                 trained, held-out scans fitted in 3D and from 2 and 5 views (Sil, Sil + CE,
#                 Sil + perceptual with a find-parts model), find-eval;
#                 writes docs/results.md (PAPER_SIZE=quick for minutes, FULL=1 for the paper's sizes)
#   make real-scans-study  every scanner convention (find-synth --scanner …, any orientation)
#                 sliced, measured and fitted with no flag against the truth, and the real
#                 retail scans of ../shared/data: writes docs/real-scans.md
#   make slice-frame-study  find-slice's +X against the true heel -> toe on 100 find-synth
#                 scans placed at random (docs/find-slice.md)
#   make bench-fit-scan  find-fit scan at the full FIND template, the old way (codes at every
#                 face, no detail stage) beside the defaults, paired, on the real retail scans
#   make web      the browser viewer (find-view): the page built (make web-page: the library in
#                 WebAssembly, three.js) with a model, in out/web; WEB_MODEL=DIR [WEB_TEMPLATE=
#                 MESH] (default: the official network from ../shared/data, imported); serve it with
#                 target/release/find-view serve out/web
#   make bench-web  the viewer's update rate while dragging a slider in headless Chromium at
#                 1,002 and 10,002 vertices, and its network against the native one
#   make data     the built-in synthetic dataset (find-synth): out/data/raw in Foot3D's
#                 layout and its FIND-style sliced copy out/data/sliced, with contact sheets
#
# Pattern rules (incremental, parallel with make -j), for a folder of templates:
#   make resample TEMPLATES_IN=templates TEMPLATES_OUT=out/templates FACES=10000
#   make slice SCANS_IN=scans SCANS_OUT=out/sliced SLICE_HEIGHT=0.08 [SLICE_FLAGS='--units mm']
# and for a folder of scans, registered to a template (9 parameters + JSON sidecar each):
#   make register SCANS_IN=scans REG_OUT=out/reg TEMPLATE=template.obj [REG_FLAGS='--trim 0.05']
#   make fit TARGETS_IN=targets FITS_OUT=out/fits MODEL=model FIT_TEMPLATE=template.obj (find-fit images)
#   make fit-scans SCANS_OUT=out/sliced SCANFITS_OUT=out/scan-fits MODEL=model FIT_TEMPLATE=t.obj
#                 (find-fit scan, then find-measure, on every sliced scan; docs/scale-out.md)
# They run BIN (default target/release, built first). From a folder of your own, with the
# tools installed: make -f /path/to/find/Makefile slice BIN=$$HOME/.local/bin SCANS_IN=scans
# (with make -C, relative paths are read inside the checkout).

CARGO   ?= cargo
PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python
BENCH_VENV ?= .venv-bench
RELEASE := target/release
# The tools the pattern rules (resample, slice, register, fit) run: this checkout's build, or
# installed ones (BIN=~/.cargo/bin, BIN=/usr/local/bin), which need no cargo build.
BIN     ?= $(RELEASE)
TOOLS   := $(if $(filter $(RELEASE),$(BIN)),build,)
DEMO    ?= out/demo

.PHONY: all build install test system-packages web web-page bench-web venv python bench-python corpus lint doc demo bench bench-slice bench-render bench-synth data data-preview resample register slice clean bench-venv train-demo bench-model fit measure-study bench-measure measure-samples bench-train-scale paper fit-scans real-scans-study slice-frame-study measure-noise bench-fit-scan bench-batch bench-scale install-size install-time install-python-time
.DELETE_ON_ERROR:

all: build

build:
	$(CARGO) build --release --locked

# The Python venv holding the reference implementations the comparison tests use.
venv: $(VENV)/.stamp
$(VENV)/.stamp: scripts/requirements.txt
	bash scripts/setup-venv.sh $(VENV)
	touch $@

# PyTorch (CPU use) for bench-model only, in its own venv: the test venv never needs it.
bench-venv: $(BENCH_VENV)/.stamp
$(BENCH_VENV)/.stamp: scripts/requirements-bench.txt
	$(PYTHON) -m venv $(BENCH_VENV)
	$(BENCH_VENV)/bin/pip install -q -r scripts/requirements-bench.txt
	touch $@

# The reader corpus of tests/io.rs: mesh files other tools wrote (OpenMesh's and meshio's
# reader tests from their PyPI source archives, pinned by SHA-256; pymeshlab's sample meshes;
# files written by MeshLab's and trimesh's writers), each with what trimesh and pymeshlab read.
CORPUS  ?= target/reader-corpus
corpus: $(CORPUS)/manifest.json
$(CORPUS)/manifest.json: scripts/reader_corpus.py $(VENV)/.stamp
	$(PY) scripts/reader_corpus.py $(CORPUS)

# The tools on PATH, stripped: make install PREFIX=~/.local (or cargo install --path . --locked
# --profile dist).
PREFIX ?= /usr/local
install: build
	install -d $(DESTDIR)$(PREFIX)/bin
	for t in $(RELEASE)/find-*; do case $$t in *.d) ;; *) install -s -m 755 $$t $(DESTDIR)$(PREFIX)/bin/ ;; esac; done

# What make install puts on disk (into a temporary PREFIX), beside the release build's size.
install-size: build
	@tmp=$$(mktemp -d) && $(MAKE) -s install PREFIX=$$tmp >/dev/null && \
	  echo "installed: $$(ls $$tmp/bin | wc -l) tools, $$(du -sh $$tmp/bin | cut -f1)" && \
	  echo "release build: $$(du -shc $$(ls $(RELEASE)/find-* | grep -v '\.d$$') | tail -1 | cut -f1)" && rm -rf $$tmp

# What `pip install ./python` takes in a fresh venv (the README's figure): the time of the
# install (a release build of the package's crate, into target/) and the venv's size.
# make install and pip install ./python from nothing built (a fresh clone; the crates already
# downloaded): each timed in a fresh target folder of its own (README).
install-time:
	@tmp=$$(mktemp -d) && start=$$(date +%s) && \
	  CARGO_TARGET_DIR=$$tmp/target $(CARGO) build --release --locked --quiet && mid=$$(date +%s) && \
	  echo "make install's build from nothing: $$((mid - start)) s on $$(nproc) cores" && \
	  python3 -m venv $$tmp/venv && mid=$$(date +%s) && \
	  CARGO_TARGET_DIR=$$tmp/target-python $$tmp/venv/bin/pip install --quiet ./python && end=$$(date +%s) && \
	  echo "pip install ./python from nothing built: $$((end - mid)) s on $$(nproc) cores" && \
	  rm -rf $$tmp

install-python-time:
	@tmp=$$(mktemp -d) && python3 -m venv $$tmp/venv && start=$$(date +%s) && \
	  $$tmp/venv/bin/pip install --quiet ./python && end=$$(date +%s) && \
	  echo "pip install ./python: $$((end - start)) s on $$(nproc) cores; venv $$(du -sh $$tmp/venv | cut -f1)" && \
	  rm -rf $$tmp

# The Python package findfoot (python/, docs/python.md) installed into the test venv, in the
# debug profile so that it reuses the test build's compiled dependencies (a user's
# `pip install ./python` builds it in release). Rebuilt when its sources or the library change.
python: $(VENV)/.findfoot-stamp
$(VENV)/.findfoot-stamp: $(VENV)/.stamp Cargo.lock python/Cargo.toml python/pyproject.toml \
		$(shell find python/src python/findfoot lib/src -type f 2>/dev/null)
	MATURIN_PEP517_ARGS="--profile dev --locked" $(PY) -m pip install --quiet --no-deps --force-reinstall ./python
	touch $@

# What CI runs (.ci/run): formatting, lints, docs, the Python package, then every test
# against the venv. The package is tested from Python (its crate has no Rust tests); it is
# built here as maturin builds it (PYO3_BUILD_EXTENSION_MODULE: no libpython linked), so
# the package's build and the tests' share every compiled dependency and feature set.
test: venv corpus lint doc python system-packages
	bash scripts/web-page.sh --if-possible $(WEB_PAGE)
	PYO3_BUILD_EXTENSION_MODULE=1 FIND_PYTHON=$(abspath $(PY)) FIND_CORPUS=$(abspath $(CORPUS)) FIND_WEB_PAGE=$(abspath $(WEB_PAGE)) $(CARGO) test --workspace --locked

# The browser viewer's page (scripts/web-page.sh: the wasm32 target, wasm-bindgen-cli and
# the npm packages installed when missing), then a page folder with a model in it.
WEB_PAGE ?= target/web/page
WEB_OUT  ?= out/web
OFFICIAL ?= ../shared/data/find-demo-model
web-page:
	bash scripts/web-page.sh $(WEB_PAGE)

web: web-page build
	@if [ -z "$(WEB_MODEL)" ] && [ ! -f $(OFFICIAL)/model.onnx ]; then \
		echo "make web: give WEB_MODEL=DIR (a find-train model folder); the official network is not at $(OFFICIAL)" >&2; exit 1; fi
	@if [ -z "$(WEB_MODEL)" ] && [ ! -f target/web/official/config.json ]; then \
		$(RELEASE)/find-train import-onnx $(OFFICIAL)/model.onnx -t $(OFFICIAL)/template.obj -o target/web/official; fi
	$(RELEASE)/find-view build --model $(or $(WEB_MODEL),target/web/official) \
		$(if $(WEB_MODEL),$(if $(WEB_TEMPLATE),-t $(WEB_TEMPLATE)),-t $(OFFICIAL)/template.obj) --page $(WEB_PAGE) -o $(WEB_OUT) --force

bench-web: web-page build system-packages
	bash scripts/bench_web.sh out/bench-web

# The Debian packages of the real-scheduler tests (Slurm, munge, GNU parallel): installed
# when missing and this user may (scripts/system-packages.sh says what to do otherwise).
system-packages:
	bash scripts/system-packages.sh

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

doc:
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps --locked

# The main job on built-in data, end to end: a procedural 400K-face foot resampled to
# several resolutions (down and up, with a vertex map), a raw scan (open at the ankle,
# randomly placed) sliced into the canonical frame and capped, the 5K template sliced at
# the same height and registered to it, and rendered from FIND's 8-view arc with the
# cap left out (contact sheet out/demo/views.png); tables of counts, topology and distances.
demo: build
	mkdir -p $(DEMO)
	$(RELEASE)/find-shapes foot --faces 400000 -o $(DEMO)/foot-400k.ply
	$(RELEASE)/find-template-resample $(DEMO)/foot-400k.ply -o $(DEMO)/foot-100k.ply --faces 100000
	$(RELEASE)/find-template-resample $(DEMO)/foot-400k.ply -o $(DEMO)/foot-20k.ply --faces 20000 --map $(DEMO)/foot-20k-map.npy
	$(RELEASE)/find-template-resample $(DEMO)/foot-400k.ply -o $(DEMO)/foot-5k.ply --faces 5000
	$(RELEASE)/find-template-resample $(DEMO)/foot-400k.ply -o $(DEMO)/foot-1k.ply --faces 1000
	$(RELEASE)/find-template-resample $(DEMO)/foot-1k.ply -o $(DEMO)/foot-1k-loop.ply --method loop --iterations 2
	$(RELEASE)/find-template-resample $(DEMO)/foot-1k.ply -o $(DEMO)/foot-1k-to-12k.ply --faces 12000
	$(RELEASE)/find-info --reference $(DEMO)/foot-400k.ply $(DEMO)/foot-*.ply
	$(RELEASE)/find-shapes scan --faces 200000 --seed 7 -o $(DEMO)/scan-raw.ply
	$(RELEASE)/find-slice $(DEMO)/scan-raw.ply -o $(DEMO)/scan.ply --transform $(DEMO)/scan-to-canonical.npy
	$(RELEASE)/find-slice $(DEMO)/foot-5k.ply -o $(DEMO)/template-5k.ply
	$(RELEASE)/find-register --template $(DEMO)/template-5k.ply --scan $(DEMO)/scan.ply -o $(DEMO)/scan-registration.npy --registered $(DEMO)/template-5k-registered.ply
	$(RELEASE)/find-info --reference $(DEMO)/scan.ply $(DEMO)/scan-raw.ply $(DEMO)/scan.ply $(DEMO)/template-5k.ply $(DEMO)/template-5k-registered.ply
	$(RELEASE)/find-render $(DEMO)/template-5k-registered.ply --views 8 --mode rgb -o $(DEMO)/views/ --contact-sheet $(DEMO)/views.png
	$(MAKE) --no-print-directory data
	$(MAKE) --no-print-directory train-demo

# The FIND model trained on a synthetic Foot3D-layout dataset (TRAIN_DATA, from make data:
# find-synth then find-slice), on a template with five toes outside the dataset
# (find-synth --template: the template identity in the T-pose, sliced like the scans, at 2K
# and 20K faces, with cap and sole masks and the 12 keypoints); the held-out foot fitted
# with the network frozen; meshes sampled at both resolutions (a scan's codes, registered
# onto the scan, the mean, a sweep along the first shape direction) and rendered into
# contact sheets. find-train prints the surface distance after every stage and the time.
# Where the official network is at OFFICIAL (../shared/data), it is imported and sampled
# too: its mean, ±2.5σ along each shape direction, and pose examples (out/train/official-*.png).
TRAIN_DATA  ?= out/data/sliced
TRAIN_OUT   ?= out/train
TRAIN_HELD  ?= 0001
TRAIN_SCAN  ?= 0002-A
# The scans `make data`'s slicing flags as much smaller than the others (0002-B, a strong
# plantarflexion whose foot runs down the leg, keeps only its forefoot at 8 cm): left out of
# the built-in data (none by default for a TRAIN_DATA of your own).
TRAIN_EXCLUDE ?= $(if $(filter out/data/sliced,$(TRAIN_DATA)),0002-B)
TRAIN_FLAGS ?= --width 64 --steps 400 --refine-steps 100 --batch 2 --lr 1e-3 --refine-lr 5e-3 \
               --samples 2000 --texture-samples 500 --register-steps 200 --weight-smooth 100 --seed 0
TRAIN_FIT_FLAGS ?= --steps 200 --lr 5e-3
OFFICIAL    ?= ../shared/data/find-demo-model
SWEEP       := --shape-sigma=-2.5 --shape-sigma 0 --shape-sigma 2.5 --shape-sigma 0,-2.5 --shape-sigma 0,2.5 \
               --shape-sigma 0,0,-2.5 --shape-sigma 0,0,2.5
train-demo: build
	@test -f $(TRAIN_DATA)/annotations.json || { echo "train-demo needs $(TRAIN_DATA)/annotations.json (make data)"; exit 1; }
	mkdir -p $(TRAIN_OUT)/sweep
	$(RELEASE)/find-synth --template -o $(TRAIN_OUT)/template-2k.ply --faces 2000 --slice-height $(SLICE_HEIGHT) --force
	$(RELEASE)/find-synth --template -o $(TRAIN_OUT)/template-20k.ply --faces 20000 --slice-height $(SLICE_HEIGHT) --force
	rm -rf $(TRAIN_OUT)/model $(TRAIN_OUT)/fitted
	$(RELEASE)/find-train train --data $(TRAIN_DATA) --template $(TRAIN_OUT)/template-2k.ply -o $(TRAIN_OUT)/model \
	    --exclude-feet $(TRAIN_HELD) $(if $(TRAIN_EXCLUDE),--exclude-scans $(TRAIN_EXCLUDE)) $(TRAIN_FLAGS)
	$(RELEASE)/find-train fit --model $(TRAIN_OUT)/model --data $(TRAIN_DATA) --feet $(TRAIN_HELD) \
	    --template $(TRAIN_OUT)/template-2k.ply -o $(TRAIN_OUT)/fitted $(TRAIN_FIT_FLAGS)
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-2k.ply --scan $(TRAIN_SCAN) -o $(TRAIN_OUT)/$(TRAIN_SCAN)-2k.ply
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-20k.ply --scan $(TRAIN_SCAN) -o $(TRAIN_OUT)/$(TRAIN_SCAN)-20k.ply
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-20k.ply --scan $(TRAIN_SCAN) --registered -o $(TRAIN_OUT)/$(TRAIN_SCAN)-20k-registered.ply
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-20k.ply --mean -o $(TRAIN_OUT)/mean-20k.ply \
	    --contact-sheet $(TRAIN_OUT)/mean-20k.png
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-20k.ply $(SWEEP) \
	    -o $(TRAIN_OUT)/sweep/shape.ply --contact-sheet $(TRAIN_OUT)/shape-sweep.png
	$(RELEASE)/find-info --reference $(TRAIN_DATA)/$(firstword $(subst -, ,$(TRAIN_SCAN)))/$(lastword $(subst -, ,$(TRAIN_SCAN)))/$(TRAIN_SCAN).obj \
	    $(TRAIN_OUT)/$(TRAIN_SCAN)-20k-registered.ply
	@# Render → fit round trip: a foot the model can represent, seen in 5 silhouettes, fitted back.
	$(RELEASE)/find-train sample --model $(TRAIN_OUT)/model --template $(TRAIN_OUT)/template-2k.ply --shape-sigma 1,-1 \
	    -o $(TRAIN_OUT)/fit-target.ply
	rm -rf $(TRAIN_OUT)/fit-masks
	$(RELEASE)/find-render $(TRAIN_OUT)/fit-target.ply --views 5 --view-set random --seed 1 --size 128 --mode silhouette \
	    --write-cameras $(TRAIN_OUT)/fit-cams.json -o $(TRAIN_OUT)/fit-masks
	$(RELEASE)/find-fit images --model $(TRAIN_OUT)/model -t $(TRAIN_OUT)/template-2k.ply --cameras $(TRAIN_OUT)/fit-cams.json \
	    --masks $(TRAIN_OUT)/fit-masks -o $(TRAIN_OUT)/fit-images --force
	$(RELEASE)/find-eval $(TRAIN_OUT)/fit-images/fit.ply $(TRAIN_OUT)/fit-target.ply \
	    --errors-ply $(TRAIN_OUT)/fit-errors.ply
	@# What the fit is for: the fitted foot measured beside the foot it was fitted to.
	$(RELEASE)/find-measure $(TRAIN_OUT)/fit-target.ply $(TRAIN_OUT)/fit-images/fit.ply --csv > $(TRAIN_OUT)/fit-measurements.csv
	$(RELEASE)/find-measure $(TRAIN_OUT)/fit-images/fit.ply --landmarks-ply $(TRAIN_OUT)/fit-landmarks.ply \
	    --picture $(TRAIN_OUT)/fit-landmarks.png
	@if [ -f $(OFFICIAL)/model.onnx ]; then \
	    set -e; rm -rf $(TRAIN_OUT)/official $(TRAIN_OUT)/official-sweep; mkdir -p $(TRAIN_OUT)/official-sweep; \
	    echo "the official network ($(OFFICIAL)):"; \
	    $(RELEASE)/find-train import-onnx $(OFFICIAL)/model.onnx -t $(OFFICIAL)/template.obj -o $(TRAIN_OUT)/official; \
	    $(RELEASE)/find-train sample --model $(TRAIN_OUT)/official -t $(OFFICIAL)/template.obj $(SWEEP) \
	        -o $(TRAIN_OUT)/official-sweep/shape.ply --contact-sheet $(TRAIN_OUT)/official-shape-sweep.png; \
	    $(RELEASE)/find-train sample --model $(TRAIN_OUT)/official -t $(OFFICIAL)/template.obj \
	        --pose-example 0 --pose-example 10 --pose-example 20 --pose-example 30 --pose-example 40 --pose-example 50 \
	        -o $(TRAIN_OUT)/official-sweep/pose.ply --contact-sheet $(TRAIN_OUT)/official-poses.png; \
	    $(RELEASE)/find-measure $(TRAIN_OUT)/official-sweep/shape-*.ply; \
	else echo "($(OFFICIAL) is absent: the official network is not sampled)"; fi
	@echo "contact sheets: $(TRAIN_OUT)/mean-20k.png $(TRAIN_OUT)/shape-sweep.png$$( [ -f $(OFFICIAL)/model.onnx ] && echo ' $(TRAIN_OUT)/official-shape-sweep.png $(TRAIN_OUT)/official-poses.png')"

# find-measure against find-synth's ground truth on 60 feet (20 subjects × 3 poses), in the
# canonical frame and, as raw scans would be, sliced into it by find-synth --slice.
measure-study: build venv
	$(PY) scripts/measure_study.py $(RELEASE) out/measure-study/canonical 20 3 100 canonical
	$(PY) scripts/measure_study.py $(RELEASE) out/measure-study/loose 20 3 100 loose

# find-measure against trimesh + scipy on the FIND template (in-process and whole process).
bench-fit-scan: build venv
	$(PY) scripts/bench_fit_scan.py --bin $(RELEASE)

# Throughput of slice + fit scan + measure three ways on this machine (make -j2, GNU parallel,
# the Slurm array on a one-node cluster of this machine): docs/scale-out.md.
bench-scale: build system-packages
	scripts/bench_scale.sh out/bench-scale 8

# 100 find-synth scans of every convention through `make -k -j2 slice fit-scans`, timed
# (docs/benchmarks.md); needs the imported network (make real-scans-study makes it).
bench-batch: build
	scripts/bench_batch.sh out/bench-batch

# The official network's mean foot and ±2σ along its first three shape directions, on the
# 44K-vertex FIND template, measured (scripts/network_samples.py): docs/find-measure.md.
measure-samples: build venv
	$(RELEASE)/find-train import-onnx $(OFFICIAL)/model.onnx -t $(OFFICIAL)/template.obj -o out/measure-samples/official -q
	$(PY) scripts/network_samples.py --bin $(RELEASE) --model out/measure-samples/official \
	    --template $(OFFICIAL)/../find-template/template.obj --work out/measure-samples

bench-measure: build venv
	$(PY) scripts/bench_measure.py --bin $(RELEASE) --mesh $(OFFICIAL)/../find-template/template.obj

# find-train's peak memory and time at a dataset's size, with and without the texture pool
# (12 scans of 100K faces and 4K textures; BENCH_TRAIN_FLAGS=--full for Foot3D's 51).
bench-train-scale: build
	$(PYTHON) scripts/bench_train_scale.py --bin $(RELEASE) --work out/bench-train $(BENCH_TRAIN_FLAGS)

# The Python package (release build) beside trimesh and pymeshlab in one process, and as
# whole processes; in its own venv, since the test venv holds the debug build.
PYBENCH_VENV ?= .venv-pybench
bench-python:
	test -x $(PYBENCH_VENV)/bin/python || $(PYTHON) -m venv $(PYBENCH_VENV)
	grep -E '^(numpy|scipy|trimesh|rtree|pymeshlab)==' scripts/requirements.txt > $(PYBENCH_VENV)/requirements.txt
	$(PYBENCH_VENV)/bin/pip install -q -r $(PYBENCH_VENV)/requirements.txt
	$(PYBENCH_VENV)/bin/pip install -q --no-deps --force-reinstall ./python
	$(PYBENCH_VENV)/bin/python scripts/bench_python.py --work out/bench-python

bench: build venv
	$(PY) scripts/bench.py --bin $(RELEASE) --work out/bench
	$(PY) scripts/bench_slice.py --bin $(RELEASE) --work out/bench
	$(CARGO) bench -q -p find --bench render --locked
	$(CARGO) bench -q -p find --bench loss --locked
	$(MAKE) bench-model

# The built-in dataset: 8 synthetic subjects × 3 scans (A = T-pose) at 20K faces, seed 0,
# in Foot3D's layout (NNNN/S/NNNN-S.obj + .mtl + .png, one annotations.json with ground
# truth), and the sliced copy FIND trains on (find-slice's cut at SLICE_HEIGHT, textures
# kept, keypoints renumbered). Contact sheets: out/data/raw.png, out/data/sliced.png.
DATA       ?= out/data
DATA_FLAGS ?= --subjects 8 --scans-per-subject 3 --faces 20000 --seed 0
data: $(DATA)/sliced/annotations.json

$(DATA)/raw/annotations.json: | build
	@mkdir -p $(DATA)
	$(RELEASE)/find-synth -o $(DATA)/raw $(DATA_FLAGS) --force --preview $(DATA)/raw.png

$(DATA)/sliced/annotations.json: $(DATA)/raw/annotations.json
	$(RELEASE)/find-synth --slice $(DATA)/raw -o $(DATA)/sliced --slice-height $(SLICE_HEIGHT) --force --preview $(DATA)/sliced.png

# The contact sheets (find-render's shading, one view per scan) come with the data.
data-preview: data
	@echo "contact sheets: $(DATA)/raw.png $(DATA)/sliced.png"

# The generator alone: one 100K-face scan on one core, the built-in dataset on two threads.
bench-synth:
	$(CARGO) bench -q -p find --bench synth --locked

# Resample every template in TEMPLATES_IN (OBJ or PLY) to FACES faces.
TEMPLATES_IN  ?= templates
TEMPLATES_OUT ?= out/templates
FACES         ?= 10000
TEMPLATE_SRC  := $(wildcard $(TEMPLATES_IN)/*.obj $(TEMPLATES_IN)/*.ply)
TEMPLATE_DST  := $(patsubst $(TEMPLATES_IN)/%,$(TEMPLATES_OUT)/%,$(basename $(TEMPLATE_SRC)))
resample: $(addsuffix -$(FACES).ply,$(TEMPLATE_DST))

$(TEMPLATES_OUT)/%-$(FACES).ply: $(TEMPLATES_IN)/%.obj | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-template-resample $< -o $@ --faces $(FACES) --quiet
$(TEMPLATES_OUT)/%-$(FACES).ply: $(TEMPLATES_IN)/%.ply | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-template-resample $< -o $@ --faces $(FACES) --quiet

# The renderer alone: soft silhouette forward + backward, hard RGB.
bench-render:
	$(CARGO) bench -p find --bench render --locked

# The FIND network (paper config) in candle and PyTorch side by side: forward, forward +
# backward and a training step at 1K/10K/100K points, peak RSS; ratios = PyTorch / candle.
bench-model: bench-venv
	$(BENCH_VENV)/bin/python scripts/bench_model.py --threads 2

# find-slice against trimesh slice_plane(cap=True) on a 100K-face foot.
bench-slice: build venv
	$(PY) scripts/bench_slice.py --bin $(RELEASE) --work out/bench

# Slice every raw scan in SCANS_IN (OBJ, PLY or STL) into the canonical frame, capped, with
# its input→canonical matrix and JSON sidecar: at find-slice's default height (8 cm above the
# heel, or just under the top of a scan that ends lower, as scripts/slurm/find-scans.sbatch
# slices), or at SLICE_HEIGHT when it is given (then a scan that ends under it is refused).
# Incremental (only changed scans are redone) and parallel with make -j.
SCANS_IN     ?= scans
SCANS_OUT    ?= out/sliced
SLICE_HEIGHT ?= 0.08
SLICE_FLAGS  ?=
SLICE_SRC    := $(wildcard $(SCANS_IN)/*.obj $(SCANS_IN)/*.ply $(SCANS_IN)/*.stl)
SLICE_DST    := $(patsubst $(SCANS_IN)/%,$(SCANS_OUT)/%,$(basename $(SLICE_SRC)))
SLICE_AT     := $(if $(filter command line environment,$(origin SLICE_HEIGHT)),--height $(SLICE_HEIGHT))
slice: $(addsuffix .ply,$(SLICE_DST))

$(SCANS_OUT)/%.ply: $(SCANS_IN)/%.obj | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-slice $< -o $@ $(SLICE_AT) --transform $(SCANS_OUT)/$*-T.npy --quiet $(SLICE_FLAGS)
$(SCANS_OUT)/%.ply: $(SCANS_IN)/%.ply | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-slice $< -o $@ $(SLICE_AT) --transform $(SCANS_OUT)/$*-T.npy --quiet $(SLICE_FLAGS)
$(SCANS_OUT)/%.ply: $(SCANS_IN)/%.stl | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-slice $< -o $@ $(SLICE_AT) --transform $(SCANS_OUT)/$*-T.npy --quiet $(SLICE_FLAGS)
# Register every scan in SCANS_IN (OBJ, PLY or STL) to TEMPLATE: REG_OUT/<scan>.npy (9 float32
# parameters, official order and convention) and REG_OUT/<scan>.json beside it.
SCANS_IN  ?= scans
REG_OUT   ?= out/reg
TEMPLATE  ?= template.obj
REG_FLAGS ?=
SCAN_SRC  := $(wildcard $(SCANS_IN)/*.obj $(SCANS_IN)/*.ply $(SCANS_IN)/*.stl)
register: $(patsubst $(SCANS_IN)/%,$(REG_OUT)/%.npy,$(basename $(SCAN_SRC)))

$(REG_OUT)/%.npy: $(SCANS_IN)/%.ply $(TEMPLATE) | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-register --template $(TEMPLATE) --scan $< -o $@ --quiet $(REG_FLAGS)
$(REG_OUT)/%.npy: $(SCANS_IN)/%.obj $(TEMPLATE) | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-register --template $(TEMPLATE) --scan $< -o $@ --quiet $(REG_FLAGS)
$(REG_OUT)/%.npy: $(SCANS_IN)/%.stl $(TEMPLATE) | $(TOOLS)
	@mkdir -p $(@D)
	$(BIN)/find-register --template $(TEMPLATE) --scan $< -o $@ --quiet $(REG_FLAGS)

# Fit every image target in TARGETS_IN (a folder NAME/ holding cams.json and masks/) with
# MODEL on FIT_TEMPLATE: FITS_OUT/NAME/fit.ply and the rest of find-fit's outputs.
# Incremental (a target is redone when its cameras or masks change) and parallel with make -j.
TARGETS_IN   ?= targets
FITS_OUT     ?= out/fits
MODEL        ?= out/demo-model
FIT_TEMPLATE ?= template.obj
FIT_FLAGS    ?=
FIT_SRC      := $(wildcard $(TARGETS_IN)/*/cams.json)
fit: $(patsubst $(TARGETS_IN)/%/cams.json,$(FITS_OUT)/%/fit.ply,$(FIT_SRC))

.SECONDEXPANSION:
$(FITS_OUT)/%/fit.ply: $(TARGETS_IN)/%/cams.json $$(wildcard $(TARGETS_IN)/%/masks/*.png) | $(TOOLS)
	$(BIN)/find-fit images --model $(MODEL) -t $(FIT_TEMPLATE) --cameras $< --masks $(TARGETS_IN)/$*/masks \
		-o $(FITS_OUT)/$* --force --quiet $(FIT_FLAGS)

# Fit MODEL (on FIT_TEMPLATE) to every sliced scan of `make slice` and measure the fit:
# SCANFITS_OUT/NAME/ (find-fit scan's outputs) and SCANFITS_OUT/NAME/measurements.json. With
# `make -j N slice fit-scans` each scan goes through slice, fit and measure as soon as its
# inputs are there (docs/scale-out.md).
SCANFITS_OUT  ?= out/scan-fits
SCANFIT_FLAGS ?=
fit-scans: $(patsubst $(SCANS_OUT)/%,$(SCANFITS_OUT)/%/measurements.json,$(SLICE_DST))
# The fits are outputs, not make's intermediates: kept after the measurements are made.
.PRECIOUS: $(SCANFITS_OUT)/%/fit.ply
$(SCANFITS_OUT)/%/fit.ply: $(SCANS_OUT)/%.ply | $(TOOLS)
	$(BIN)/find-fit scan --model $(MODEL) --template $(FIT_TEMPLATE) --scan $< -o $(@D) --force --quiet $(SCANFIT_FLAGS)
# The fit in the scan's canonical frame (written beside fit.ply, before it) is measured in
# that frame (--frame canonical: it is there by construction);
# a failed measurement leaves neither the JSON nor its temporary.
$(SCANFITS_OUT)/%/measurements.json: $(SCANFITS_OUT)/%/fit.ply
	$(BIN)/find-measure $(@D)/fit-canonical.ply --frame canonical --json > $@.tmp || { rm -f $@.tmp; exit 1; }
	mv $@.tmp $@

# make splits names at spaces: the folder rules refuse a folder holding such a file, naming
# it, rather than making something of its pieces.
ifneq ($(filter slice register fit-scans,$(MAKECMDGOALS)),)
SPACED := $(shell find $(SCANS_IN) -maxdepth 1 -name '* *' 2>/dev/null)
ifneq ($(SPACED),)
$(error $(SCANS_IN) holds a file name with a space ($(SPACED)): make cannot take it; rename it, or run find-slice, find-register and find-fit on it directly)
endif
endif

# Real scans in, right numbers out (scripts/real_scans_study.py): docs/real-scans.md.
# find-measure's roughness reading on a scan with noise added (docs/find-measure.md).
measure-noise: build venv
	$(PY) scripts/measure_noise.py --bin $(RELEASE) --scan out/demo/scan.ply

real-scans-study: build venv
	$(PY) scripts/real_scans_study.py --bin $(RELEASE) --work out/real-scans

# find-slice's heel -> toe against the truth on 100 find-synth scans placed at random
# (scripts/slice_frame_study.py): docs/find-slice.md.
slice-frame-study: build venv
	$(PY) scripts/slice_frame_study.py --bin $(RELEASE) --work out/slice-frame

clean:
	$(CARGO) clean
	rm -rf out

# The paper's tables on generated data: FIND (all scans, T-pose only, without the pose vector,
# without the texture loss) and PCA (all, T-pose only) trained on find-synth feet, every scan
# of the held-out feet fitted by each (find-fit scan) and by the full model from 2 and 5
# views (find-fit images: silhouettes, then with find-parts' part loss or perceptual term),
# measured by find-eval; docs/results.md. Resumable: finished
# steps in PAPER_OUT are skipped.
PAPER_SIZE ?= $(if $(FULL),full,default)
PAPER_OUT  ?= out/paper-$(PAPER_SIZE)
paper: build venv
	$(PY) scripts/paper.py $(PAPER_OUT) --size $(PAPER_SIZE) --bin $(RELEASE) --results docs/results.md --python $(PY)
