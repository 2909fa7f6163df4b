# One virtual environment in .venv; every target installs it first if needed.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test train eval-modeling eval-manipulation clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gamma-jax demo --out out/demo

# `gamma-jax train` without CONFIG runs the recipe of this machine's shipped weights: `cpu` on a CPU (gamma_cpu), `gpu`
# then `gpu_finetune`, `gpu_finetune2`, `gpu_finetune3` with an accelerator (gamma_gpu). CONFIG=smoke|cpu|gpu|gpu_finetune|gpu_finetune2|gpu_finetune3|paper picks one preset;
# TRAIN_ARGS adds options (e.g. --deadline 390, --set train.epochs=4). Renders missing data, resumes a killed run.
train: $(STAMP)
	$(BIN)/gamma-jax train $(if $(CONFIG),--config $(CONFIG)) $(TRAIN_ARGS)

# Table I (unseen instances / unseen categories, clean and with sensor realism) with the shipped weights. Defaults
# keep it to minutes on a CPU; EVAL_ARGS="" runs the gpu preset's full splits (20 states x 5 views an object).
EVAL_ARGS ?= --limit 12 --set data.states=2 --set data.views=2 --set data.render.backend=native
eval-modeling: $(STAMP)
	$(BIN)/gamma-jax eval table1 --config gpu $(EVAL_ARGS) --robustness --out experiments/results/modeling

# Table II: `eval manipulation` on both test splits for every variant (MANIP_JOBS at once), then `eval table2`. The
# defaults keep it to about an hour on a 2-core CPU; the committed table's command is in its table2.md.
MANIP_ARGS ?= --limit 2 --trials 2
MANIP_JOBS ?= 1
MANIP_OUT ?= experiments/results/manipulation
eval-manipulation: $(STAMP)
	for split in unseen-instances unseen-categories; do for variant in full no-affordance no-adaptation oracle; do \
	  echo $$split $$variant; done; done | xargs -P $(MANIP_JOBS) -L 1 sh -c '$(BIN)/gamma-jax eval manipulation \
	  --split $$0 --variant $$1 $(MANIP_ARGS) --out $(MANIP_OUT)/manip_$$(echo $$0 | tr - _)_$$1.json'
	$(BIN)/gamma-jax eval table2 --results $(MANIP_OUT)

# TEST_WORKERS pytest-xdist processes (2 on the 2-core CI machine: 742 s against 963 s for one, cold JAX cache, 2026-12-17);
# TEST_WORKERS=0 runs in one process. --dist loadfile keeps each test file on one worker, so a module's expensive
# fixtures (compiled refits, the tiny network, the tiny training data) are built once, not once per worker: 686 s
# against 792 s with the default per-test distribution (fresh clones, cold cache, 2-core CPU, 2026-12-17).
# At f0251e6 (2026-12-24, nothing else running): 635 tests in 445-478 s (two runs), fresh clones, cold cache.
# At 6000317 (fewer recompiles, experiments/results/recompiles_cpu/): 636 tests in 339 s, the same way (.ci/run).
TEST_WORKERS ?= 2
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

clean:
	rm -rf out .pytest_cache
