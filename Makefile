# Two idempotent entry points: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test setup clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[train,dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/c2ftp demo

test: $(STAMP)
	$(BIN)/python -m pytest -q tests

clean:
	rm -rf $(VENV)

# Reproduce the two shipped edge models from ../shared (CPU, 2 cores: about 100 minutes;
# the stages of a column run in parallel, one core each):
#   highway (c2ftp-edge):        coarse on US-101 (NGSIM + CommonRoad), joint on US-101
#   urban   (c2ftp-edge-urban):  coarse on US-101 + MONA, joint on US-101 + MONA
#   both share one denoiser trained on all three domains.
# Mixing MONA into the coarse stage costs the US-101 validation splits 11-22 % (README,
# "Domains"), hence two models. Every stage runs its whole schedule (full passes over the
# training split for coarse and joint) with a cosine learning rate and early stopping on
# val; `--resume` continues an interrupted stage. The weights below, the sample placement
# and the noise were chosen on the validation splits (README, "Training recipe").
SHARED ?= ../shared/data
MSE_W ?= 0.05
JOINT_MSE_W ?= 3.0
HW_W ?= 0.0
URBAN_W ?= 0.0
HW_PLACEMENT ?= by_probability
URBAN_PLACEMENT ?= by_probability
NOISE ?= latin_hypercube
US101 := data/metric data/commonroad
ALL := data/metric data/commonroad data/mona
HW ?= models/edge
URBAN ?= models/edge-urban
TRAIN := $(BIN)/c2ftp train --preset edge --resume --quiet
SCHED := --train-set lr_schedule=cosine
COARSE := --epochs 12 --max-train-samples 0 $(SCHED) --train-set early_stop_patience=3 --train-set coarse_mse_weight=$(MSE_W)
JOINT := --epochs 4 --max-train-samples 0 $(SCHED) --train-set early_stop_patience=2 --train-set joint_mse_weight=$(JOINT_MSE_W) \
	--train-set joint_noise=$(NOISE)
.PHONY: data train-edge ship-edge
data: $(STAMP)
	$(BIN)/c2ftp prepare --source ngsim-metric $(SHARED)/ngsim/chenshimao_us101_partial --out data/metric
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/ngsim/commonroad_us101 --out data/commonroad
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/mona/east --out data/mona

train-edge: data
	$(TRAIN) denoiser --data $(ALL) --out $(URBAN) $(SCHED) --train-set early_stop_patience=10
	$(TRAIN) vlstm --data $(ALL) --out $(URBAN) $(SCHED)
	$(TRAIN) coarse --data $(ALL) --out $(URBAN) $(COARSE)
	$(TRAIN) coarse --data $(US101) --out $(HW) $(COARSE)
	cp $(URBAN)/denoiser.pt $(HW)/denoiser.pt
	$(TRAIN) joint --data $(ALL) --out $(URBAN) $(JOINT) --train-set joint_coarse_weight=$(URBAN_W)
	$(TRAIN) joint --data $(US101) --out $(HW) $(JOINT) --train-set joint_coarse_weight=$(HW_W)

EVAL = $(BIN)/c2ftp evaluate --seeds 0,1,2 --threads 1
ship-edge: $(STAMP)
	$(BIN)/c2ftp export --checkpoint $(HW) --out c2ftp/assets/c2ftp-edge --check --data data/metric/test.npz \
		--placement $(HW_PLACEMENT) --noise $(NOISE) --roads highway
	$(BIN)/c2ftp export --checkpoint $(URBAN) --out c2ftp/assets/c2ftp-edge-urban --check --data data/mona/test.npz \
		--placement $(URBAN_PLACEMENT) --noise $(NOISE) --roads "highway and urban"
	for m in c2ftp-edge:$(HW) c2ftp-edge-urban:$(URBAN); do b=$${m%%:*}; r=$${m#*:}; \
		$(EVAL) --bundle c2ftp/assets/$$b --data data/metric/test.npz --grid-val data/metric/val.npz --vlstm $(URBAN)/vlstm.pt \
			--json $$r/eval_ngsim_metric.json --plot $$r/cases_ngsim_metric.png || exit 1; \
		$(EVAL) --bundle c2ftp/assets/$$b --data data/commonroad/test.npz --grid-val data/metric/val.npz --vlstm $(URBAN)/vlstm.pt \
			--json $$r/eval_commonroad.json --plot $$r/cases_commonroad.png || exit 1; \
		$(EVAL) --bundle c2ftp/assets/$$b --data data/mona/test.npz --grid-val data/mona/val.npz --vlstm $(URBAN)/vlstm.pt \
			--json $$r/eval_mona.json --plot $$r/cases_mona.png || exit 1; done
	$(BIN)/c2ftp export --checkpoint $(HW) --out c2ftp/assets/c2ftp-edge --check --data data/metric/test.npz \
		--placement $(HW_PLACEMENT) --noise $(NOISE) --roads highway \
		--metrics ngsim_metric=$(HW)/eval_ngsim_metric.json,commonroad=$(HW)/eval_commonroad.json,mona=$(HW)/eval_mona.json
	$(BIN)/c2ftp export --checkpoint $(URBAN) --out c2ftp/assets/c2ftp-edge-urban --check --data data/mona/test.npz \
		--placement $(URBAN_PLACEMENT) --noise $(NOISE) --roads "highway and urban" \
		--metrics ngsim_metric=$(URBAN)/eval_ngsim_metric.json,commonroad=$(URBAN)/eval_commonroad.json,mona=$(URBAN)/eval_mona.json

# Mutation testing (tests/MUTATION.md): mutmut 2 over runtime/ and the masking code, each
# file with its fast tests (mutmut_config.py), in a copy of the tree (tests/run_mutation.sh).
# Not part of `make test`: ~1,250 mutants at 1-8 s each, roughly an hour on this VM.
.PHONY: mutation
mutation: $(STAMP)
	$(BIN)/pip install --quiet -e '.[mutation]'
	PATH="$(abspath $(BIN)):$$PATH" tests/run_mutation.sh
