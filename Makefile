# One virtual environment in .venv; every target installs it first if needed.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test train eval-modeling clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gamma-jax demo --out out/demo

# CONFIG=cpu|gpu (default: gpu when JAX sees an accelerator); renders missing data first, resumes a killed run.
train: $(STAMP)
	config=$(or $(CONFIG),$$($(BIN)/python -c 'from gamma_jax.training.config import default_preset; print(default_preset())' | tail -n 1)); \
	$(BIN)/gamma-jax train --config $$config --out out/train/$$config

# Table I (unseen instances / unseen categories, clean and with sensor realism) with the shipped weights. Defaults
# keep it to minutes on a CPU; EVAL_ARGS="" runs the gpu preset's full splits (20 states x 5 views an object).
EVAL_ARGS ?= --limit 12 --states 2 --views 2 --backend native
eval-modeling: $(STAMP)
	$(BIN)/gamma-jax eval table1 --config gpu $(EVAL_ARGS) --robustness --out experiments/results/modeling

test: $(STAMP)
	$(BIN)/python -m pytest -q

clean:
	rm -rf out .pytest_cache
