# find: build, test, demo, benchmarks, and pattern rules for resampling templates.
#
#   make demo     the main job end to end on built-in data (procedural foot → resolutions)
#   make test     everything CI runs: fmt and clippy, docs, the Python venv for the
#                 comparison tests, then cargo test
#   make bench    our tools side by side with pymeshlab, trimesh and scipy, with ratios;
#                 then the renderer's timings and the FIND network against PyTorch
#   make bench-model  the FIND network in candle and in PyTorch (CPU, 2 threads), with ratios
#
# Pattern rules (incremental, parallel with make -j), for a folder of templates:
#   make resample TEMPLATES_IN=templates TEMPLATES_OUT=out/templates FACES=10000
#   make slice SCANS_IN=scans SCANS_OUT=out/sliced SLICE_HEIGHT=0.08
# and for a folder of scans, registered to a template (9 parameters + JSON sidecar each):
#   make register SCANS_IN=scans REG_OUT=out/reg TEMPLATE=template.obj [REG_FLAGS='--trim 0.05']

CARGO   ?= cargo
PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python
BENCH_VENV ?= .venv-bench
RELEASE := target/release
DEMO    ?= out/demo

.PHONY: all build test venv bench-venv lint doc demo bench bench-slice bench-render bench-model resample register slice clean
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

# What CI runs (.ci/run): formatting, lints, docs, then every test against the venv.
test: venv lint doc
	FIND_PYTHON=$(abspath $(PY)) $(CARGO) test --workspace --locked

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

bench: build venv
	$(PY) scripts/bench.py --bin $(RELEASE) --work out/bench
	$(PY) scripts/bench_slice.py --bin $(RELEASE) --work out/bench
	$(CARGO) bench -q -p find --bench render --locked
	$(CARGO) bench -q -p find --bench loss --locked
	$(MAKE) bench-model

# Resample every template in TEMPLATES_IN (OBJ or PLY) to FACES faces.
TEMPLATES_IN  ?= templates
TEMPLATES_OUT ?= out/templates
FACES         ?= 10000
TEMPLATE_SRC  := $(wildcard $(TEMPLATES_IN)/*.obj $(TEMPLATES_IN)/*.ply)
TEMPLATE_DST  := $(patsubst $(TEMPLATES_IN)/%,$(TEMPLATES_OUT)/%,$(basename $(TEMPLATE_SRC)))
resample: $(addsuffix -$(FACES).ply,$(TEMPLATE_DST))

$(TEMPLATES_OUT)/%-$(FACES).ply: $(TEMPLATES_IN)/%.obj | build
	@mkdir -p $(@D)
	$(RELEASE)/find-template-resample $< -o $@ --faces $(FACES) --quiet
$(TEMPLATES_OUT)/%-$(FACES).ply: $(TEMPLATES_IN)/%.ply | build
	@mkdir -p $(@D)
	$(RELEASE)/find-template-resample $< -o $@ --faces $(FACES) --quiet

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

# Slice every raw scan in SCANS_IN (OBJ or PLY) into the canonical frame at SLICE_HEIGHT
# above its lowest point, capped, with its input→canonical matrix and JSON sidecar.
# Incremental (only changed scans are redone) and parallel with make -j.
SCANS_IN     ?= scans
SCANS_OUT    ?= out/sliced
SLICE_HEIGHT ?= 0.08
SLICE_SRC    := $(wildcard $(SCANS_IN)/*.obj $(SCANS_IN)/*.ply)
SLICE_DST    := $(patsubst $(SCANS_IN)/%,$(SCANS_OUT)/%,$(basename $(SLICE_SRC)))
slice: $(addsuffix .ply,$(SLICE_DST))

$(SCANS_OUT)/%.ply: $(SCANS_IN)/%.obj | build
	@mkdir -p $(@D)
	$(RELEASE)/find-slice $< -o $@ --height $(SLICE_HEIGHT) --transform $(SCANS_OUT)/$*-T.npy --quiet
$(SCANS_OUT)/%.ply: $(SCANS_IN)/%.ply | build
	@mkdir -p $(@D)
	$(RELEASE)/find-slice $< -o $@ --height $(SLICE_HEIGHT) --transform $(SCANS_OUT)/$*-T.npy --quiet
# Register every scan in SCANS_IN (OBJ or PLY) to TEMPLATE: REG_OUT/<scan>.npy (9 float32
# parameters, official order and convention) and REG_OUT/<scan>.json beside it.
SCANS_IN  ?= scans
REG_OUT   ?= out/reg
TEMPLATE  ?= template.obj
REG_FLAGS ?=
SCAN_SRC  := $(wildcard $(SCANS_IN)/*.obj $(SCANS_IN)/*.ply)
register: $(patsubst $(SCANS_IN)/%,$(REG_OUT)/%.npy,$(basename $(SCAN_SRC)))

$(REG_OUT)/%.npy: $(SCANS_IN)/%.ply $(TEMPLATE) | build
	@mkdir -p $(@D)
	$(RELEASE)/find-register --template $(TEMPLATE) --scan $< -o $@ --quiet $(REG_FLAGS)
$(REG_OUT)/%.npy: $(SCANS_IN)/%.obj $(TEMPLATE) | build
	@mkdir -p $(@D)
	$(RELEASE)/find-register --template $(TEMPLATE) --scan $< -o $@ --quiet $(REG_FLAGS)

clean:
	$(CARGO) clean
	rm -rf out
