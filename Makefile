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
# each): denoiser, vanilla-LSTM baseline, coarse module and joint stage on all three
# domains (NGSIM US-101, CommonRoad US-101, MONA). Every stage runs its whole schedule
# (full passes over the training split for coarse and joint) with a cosine learning rate
# and early stopping on val; `--resume` continues an interrupted stage. The weights, the
# sample placement and the noise were chosen on the validation splits, and so was one model
# for all roads over a US-101-only coarse + joint stage (`make train-ablation`; docs/RESULTS.md,
# "Domains"). The 1.2 release shipped two bundles (highway and urban); this one ships one.
SHARED ?= ../shared/data
MSE_W ?= 0.05
JOINT_MSE_W ?= 3.0
JOINT_W ?= 0.0
PLACEMENT ?= by_probability
NOISE ?= latin_hypercube
US101 := data/metric data/commonroad
ALL := data/metric data/commonroad data/mona
EDGE ?= models/edge
ABLATION ?= runs/edge-us101-only
TRAIN := $(BIN)/c2ftp train --preset edge --resume --quiet
# augmentation of the C2F-TP stages' training batches (docs/DESIGN.md §4; chosen on val,
# docs/RESULTS.md, "Recipe pilots"); the baselines (vanilla LSTM, WTA MLP) train without it
AUG ?= --train-set aug_mirror_p=0.5 --train-set aug_speed_range=0.15 --train-set aug_truncate_p=0.3
LAT ?=
JOINT_PLACEMENT ?= by_probability
# the coarse samples' jerk beside min-of-K in the joint stage (docs/RESULTS.md, "Shipped edge model (bundle 1.6)")
JOINT_JERK_W ?= 1.0
# the final run's settings, off by default (1.6's recipe; with all of them on, lab/runs/final-run-1.7
# lost at 5 s on every test split: docs/RESULTS.md, "The final run"): COARSE_MODEL="--model-set residual_ramp=true"
# JOINT_NEAR_W=1.0 (docs/RESULTS.md, "Where the first second goes"; the joint and refine stages
# continue the coarse module's architecture)
COARSE_MODEL ?=
JOINT_NEAR_W ?= 0.0
# REPEAT="--repeat data/commonroad=4": CommonRoad's train samples 4 x in the coarse, joint and refine
# stages (its loss in the ramp coarse stage is a matter of its share: docs/RESULTS.md, "Where
# CommonRoad's loss comes from"); REFINE_EXTRA: stage-3 settings after the recipe's (the last
# --train-set of a key wins), e.g. "--train-set refine_lr=1e-4 --train-set refine_near_weight=3.0
# --train-set refine_jerk_weight=10.0" (docs/RESULTS.md, "Stage-3 pilots on the candidate's joint module")
REPEAT ?=
REFINE_EXTRA ?=
SCHED := --train-set lr_schedule=cosine
COARSE := --epochs 12 --max-train-samples 0 $(SCHED) --train-set early_stop_patience=3 --train-set coarse_mse_weight=$(MSE_W) $(AUG) $(LAT) \
	$(COARSE_MODEL)
JOINT := --epochs 4 --max-train-samples 0 $(SCHED) --train-set early_stop_patience=2 --train-set joint_mse_weight=$(JOINT_MSE_W) \
	--train-set joint_noise=$(NOISE) --train-set joint_coarse_weight=$(JOINT_W) --train-set joint_placement=$(JOINT_PLACEMENT) \
	--train-set joint_jerk_weight=$(JOINT_JERK_W) --train-set joint_near_weight=$(JOINT_NEAR_W) $(AUG) $(LAT)
# stage 3 (docs/DESIGN.md §9): the denoiser fine-tuned through the unrolled loop from the joint
# coarse module's samples (frozen), its eps on the 8 lowest DCT components per axis; chosen on
# val (docs/RESULTS.md, "Fine stage")
REFINE := --epochs 12 --max-train-samples 30000 $(SCHED) --train-set early_stop_patience=3 --train-set refine_lr=2e-4 \
	--train-set refine_sample_weight=0.1 --model-set eps_basis=8 --model-set eps_basis_kind=dct $(AUG) $(REFINE_EXTRA)
.PHONY: data train-edge train-ablation ship-edge train-denoiser train-coarse train-refine
data: $(STAMP)
	$(BIN)/c2ftp prepare --source ngsim-metric $(SHARED)/ngsim/chenshimao_us101_partial --out data/metric
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/ngsim/commonroad_us101 --out data/commonroad
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/mona/east --out data/mona

# the vanilla-LSTM baseline's validation MSE jumps from epoch to epoch (early stopping
# stopped it at epoch 7 of 30, val 17.0 against 13.6 at the end), so it runs all 30 epochs
train-denoiser: data
	$(TRAIN) denoiser --data $(ALL) --out $(EDGE) $(SCHED) --train-set early_stop_patience=10 $(AUG)
	$(TRAIN) vlstm --data $(ALL) --out $(EDGE) $(SCHED)
train-coarse: data
	$(TRAIN) coarse --data $(ALL) $(REPEAT) --out $(EDGE) $(COARSE)
train-edge: train-denoiser train-coarse
	$(TRAIN) joint --data $(ALL) $(REPEAT) --out $(EDGE) $(JOINT)
	$(TRAIN) refine --data $(ALL) $(REPEAT) --out $(EDGE) $(REFINE)
train-refine: $(STAMP)
	$(TRAIN) refine --data $(ALL) $(REPEAT) --out $(EDGE) $(REFINE)

# the US-101-only ablation (coarse + joint on NGSIM + CommonRoad, the shipped denoiser)
train-ablation: train-denoiser
	mkdir -p $(ABLATION) && cp $(EDGE)/denoiser.pt $(ABLATION)/denoiser.pt
	$(TRAIN) coarse --data $(US101) --out $(ABLATION) $(COARSE)
	$(TRAIN) joint --data $(US101) --out $(ABLATION) $(JOINT)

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
ship-edge: $(STAMP)
	$(EXPORT) --checkpoint $(EDGE) --out runtime/c2ftp_runtime/bundles/c2ftp-edge --roads "highway and urban"
	$(call evaluate,runtime/c2ftp_runtime/bundles/c2ftp-edge,$(EDGE))
	$(EXPORT) --checkpoint $(EDGE) --out runtime/c2ftp_runtime/bundles/c2ftp-edge --roads "highway and urban" $(METRICS)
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
