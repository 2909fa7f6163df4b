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

# `gamma-jax train` without CONFIG runs the recipe of this machine's shipped weights: `cpu` on a CPU (gamma_cpu), `gpu`
# then `gpu_finetune`, then `gpu_finetune2` with an accelerator (gamma_gpu). CONFIG=smoke|cpu|gpu|gpu_finetune|gpu_finetune2|paper picks one preset;
# TRAIN_ARGS adds options (e.g. --deadline 390, --set train.epochs=4). Renders missing data, resumes a killed run.
train: $(STAMP)
	$(BIN)/gamma-jax train $(if $(CONFIG),--config $(CONFIG)) $(TRAIN_ARGS)

# Table I (unseen instances / unseen categories, clean and with sensor realism) with the shipped weights. Defaults
# keep it to minutes on a CPU; EVAL_ARGS="" runs the gpu preset's full splits (20 states x 5 views an object).
EVAL_ARGS ?= --limit 12 --set data.states=2 --set data.views=2 --set data.render.backend=native
eval-modeling: $(STAMP)
	$(BIN)/gamma-jax eval table1 --config gpu $(EVAL_ARGS) --robustness --out experiments/results/modeling

test: $(STAMP)
	$(BIN)/python -m pytest -q

clean:
	rm -rf out .pytest_cache
