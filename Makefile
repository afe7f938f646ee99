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

# Reproduce the shipped edge model from ../shared (CPU: about 25 minutes on 2 cores; the
# vanilla-LSTM baseline is unchanged since bundle 1.0 and takes 2 more minutes).
SHARED ?= ../shared/data/ngsim
RUN ?= models/edge
BUNDLE ?= c2ftp/assets/c2ftp-edge
EVAL_NGSIM ?= data/metric/test.npz
.PHONY: data train-edge ship-edge
data: $(STAMP)
	$(BIN)/c2ftp prepare --source ngsim-metric $(SHARED)/chenshimao_us101_partial --out data/metric
	$(BIN)/c2ftp prepare --source commonroad $(SHARED)/commonroad_us101 --out data/commonroad

train-edge: data
	for stage in denoiser vlstm coarse joint; do \
		$(BIN)/c2ftp train $$stage --data data/metric data/commonroad --preset edge --out $(RUN) --resume || exit 1; done

ship-edge: $(STAMP)
	$(BIN)/c2ftp export --checkpoint $(RUN) --out runs/candidate --check --data data/metric/test.npz
	$(BIN)/c2ftp evaluate --bundle runs/candidate --data $(EVAL_NGSIM) --seeds 0,1,2 --threads 1 --vlstm $(RUN)/vlstm.pt \
		--json $(RUN)/eval_ngsim_metric.json --plot $(RUN)/cases_ngsim_metric.png
	$(BIN)/c2ftp evaluate --bundle runs/candidate --data data/commonroad/test.npz --seeds 0,1,2 --threads 1 --vlstm $(RUN)/vlstm.pt \
		--json $(RUN)/eval_commonroad.json --plot $(RUN)/cases_commonroad.png
	$(BIN)/c2ftp export --checkpoint $(RUN) --out $(BUNDLE) --check --data data/metric/test.npz \
		--metrics ngsim_metric=$(RUN)/eval_ngsim_metric.json,commonroad=$(RUN)/eval_commonroad.json

# Mutation testing (tests/MUTATION.md): mutmut 2 over runtime/ and the masking code, each
# file with its fast tests (mutmut_config.py). Not part of `make test`: about 40 minutes
# on one core of this 2-core VM. Resumable: mutmut keeps its cache in .mutmut-cache.
.PHONY: mutation
mutation: $(STAMP)
	$(BIN)/pip install --quiet -e '.[mutation]'
	$(BIN)/mutmut run --disable-mutation-types string,fstring || true
	$(BIN)/python -m tests.mutation_report > tests/MUTATION.md.tmp; rc=$$?; mv tests/MUTATION.md.tmp tests/MUTATION.md; exit $$rc
