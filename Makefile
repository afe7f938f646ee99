# Two idempotent entry points: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test setup clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# both distributions, editable: the runtime (runtime/, c2ftp-runtime, with its native core)
# first, then the training project that depends on it
$(STAMP): $(BIN)/python pyproject.toml runtime/pyproject.toml
	$(BIN)/pip install --quiet torch==2.13.0 pybind11 "setuptools>=77" wheel
	$(BIN)/pip install --quiet -e runtime/ --no-build-isolation
	$(BIN)/pip install --quiet -e '.[train,dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/c2ftp demo

test: $(STAMP)
	$(BIN)/python -m pytest -q tests runtime/tests

# (re)build the runtime's native core in place, loudly: a compile error fails here (setup.py
# otherwise skips a failed build and the runtime falls back to numpy), and so does a core
# that is not the one the sources on disk give (c2ftp_runtime.backends.native_stale)
.PHONY: native
native: $(BIN)/python
	$(BIN)/pip install --quiet pybind11 "setuptools>=77" wheel
	C2FTP_NATIVE_REQUIRED=1 $(BIN)/pip install -e runtime/ --no-build-isolation
	C2FTP_BACKEND=native $(BIN)/python -c "import sys, c2ftp_runtime.backends as b; i = b.backend_info(); \
		print(i); sys.exit(0 if i['backend'] == 'native' and not i['stale'] else \
		'make native: the native core is not in use or stale: ' + str(b.native_stale() or i))"

# the runtime's wheel (default bundle inside) for a vehicle computer: dist/c2ftp_runtime-*.whl
.PHONY: wheel
wheel: $(STAMP)
	$(BIN)/pip wheel --quiet --no-deps --wheel-dir dist runtime/
	@ls -l dist/c2ftp_runtime-*.whl

clean:
	rm -rf $(VENV)

# Reproduce the shipped edge model from ../shared (CPU, 2 cores: about 100 minutes; run
# `make -j2 train-edge` to train the denoiser and the coarse module side by side, one core
# each). The recipe -- each stage's data, repeats, epochs and settings -- is code:
# c2ftp/training/recipes.py (`edge`; `us101-only`, the ablation: coarse + joint on NGSIM +
# CommonRoad over the shipped denoiser). `--resume` continues an interrupted stage. The 1.2
# release shipped two bundles (highway and urban); this one ships one.
SHARED ?= ../shared/data
PLACEMENT ?= by_probability
NOISE ?= latin_hypercube
EDGE ?= models/edge
ABLATION ?= runs/edge-us101-only
TRAIN = $(BIN)/c2ftp train --recipe $(1) --out $(2) --resume --quiet --stage
.PHONY: data train-edge train-ablation ship-edge train-denoiser train-coarse train-refine
data: $(STAMP)
	$(BIN)/c2ftp prepare --source ngsim-metric $(SHARED)/ngsim/chenshimao_us101_partial --out data/metric
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/ngsim/commonroad_us101 --out data/commonroad
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/mona/east --out data/mona

train-denoiser: data
	$(call TRAIN,edge,$(EDGE)) denoiser
	$(call TRAIN,edge,$(EDGE)) vlstm
train-coarse: data
	$(call TRAIN,edge,$(EDGE)) coarse
train-edge: train-denoiser train-coarse
	$(call TRAIN,edge,$(EDGE)) joint
	$(call TRAIN,edge,$(EDGE)) refine
train-refine: $(STAMP)
	$(call TRAIN,edge,$(EDGE)) refine

train-ablation: train-denoiser
	mkdir -p $(ABLATION) && cp $(EDGE)/denoiser.pt $(ABLATION)/denoiser.pt
	$(call TRAIN,us101-only,$(ABLATION)) coarse
	$(call TRAIN,us101-only,$(ABLATION)) joint

WTA := $(EDGE)/wta/seed0/wta.pt,$(EDGE)/wta/seed1/wta.pt,$(EDGE)/wta/seed2/wta.pt
EVAL = $(BIN)/c2ftp evaluate --seeds 0,1,2 --threads 1 --wta $(WTA)
EXPORT = $(BIN)/c2ftp export --check --data data/metric/test.npz --placement $(PLACEMENT) --noise $(NOISE)
# evaluate RUN with BUNDLE on the three test splits: $(call evaluate,BUNDLE,RUN)
define evaluate
	$(EVAL) --bundle $(1) --data data/metric/test.npz --grid-val data/metric/val.npz --vlstm $(EDGE)/vlstm.pt \
		--json $(2)/eval_ngsim_metric.json --plot $(2)/cases_ngsim_metric.png
	$(EVAL) --bundle $(1) --data data/commonroad/test.npz --grid-val data/metric/val.npz --vlstm $(EDGE)/vlstm.pt \
		--json $(2)/eval_commonroad.json --plot $(2)/cases_commonroad.png
	$(EVAL) --bundle $(1) --data data/mona/test.npz --grid-val data/mona/val.npz --vlstm $(EDGE)/vlstm.pt \
		--json $(2)/eval_mona.json --plot $(2)/cases_mona.png
endef
METRICS = --metrics ngsim_metric=$(EDGE)/eval_ngsim_metric.json,commonroad=$(EDGE)/eval_commonroad.json,mona=$(EDGE)/eval_mona.json
# the shipped bundle: the run exported with parity (the plain loop, runs/edge-plain), its sampling
# settings chosen on every domain's val split (c2ftp calibrate: tau, the refinement's weight per
# step, kinematic samples for turning histories; docs/RESULTS.md, "Calibration"), evaluated, and
# written again with the evaluations in its manifest
SHIPPED := runtime/c2ftp_runtime/bundles/c2ftp-edge
VAL := --val ngsim=data/metric/val.npz --val commonroad=data/commonroad/val.npz --val mona=data/mona/val.npz
TEST := --test ngsim=data/metric/test.npz --test commonroad=data/commonroad/test.npz --test mona=data/mona/test.npz
CALIB_STEPS ?= 5
ship-edge: $(STAMP)
	$(EXPORT) --checkpoint $(EDGE) --out runs/edge-plain --roads "highway and urban"
	$(BIN)/c2ftp calibrate --bundle runs/edge-plain --steps $(CALIB_STEPS) $(VAL) $(TEST) \
		--json $(EDGE)/calibration.json --out $(SHIPPED)
	$(call evaluate,$(SHIPPED),$(EDGE))
	$(BIN)/c2ftp calibrate --bundle runs/edge-plain --settings-from $(EDGE)/calibration.json --out $(SHIPPED) $(METRICS)
	$(EXPORT) --checkpoint $(ABLATION) --out runs/ablation-bundle --roads highway
	$(call evaluate,runs/ablation-bundle,$(ABLATION))

# Mutation testing (tests/MUTATION.md): mutmut 3 over runtime/ and c2ftp's data, metrics,
# losses, training, evaluation, export and CLI code, file by file in a copy of the tree
# (tests/run_mutation.sh), each mutant against the tests of its file (tests/mutation_tests.py)
# that execute the mutated function; `make mutation FILES="c2ftp/metrics/trajectory.py ..."`
# runs some files and keeps the rest's last results. Not part of `make test`: hours for every
# file on this VM (MUTATION_JOBS=2; 2-8 s a mutant, c2ftp/training/cli.py alone ~800 mutants).
# Each file is capped at 90 minutes; one run on its own and stopped there goes on with
# `MUTATION_RESUME=1 MUTATION_WORK=<its copy> make mutation FILES=<the file>`.
.PHONY: mutation
mutation: $(STAMP)
	$(BIN)/pip install --quiet -e '.[mutation]'
	PATH="$(abspath $(BIN)):$$PATH" tests/run_mutation.sh $(FILES)
