# Two commands set everything up on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast bench venv clean reward-demo

$(STAMP): setup.cfg pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[train,env,test]'
	@# headless Chromium renders the field report in tests/field (skipped where it cannot be installed)
	@if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
		export DEBIAN_FRONTEND=noninteractive; apt-get install -y -q chromium || \
		{ apt-get update -q && apt-get install -y -q chromium; } || echo "chromium not installed"; fi
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(BIN)/splash sim play --blue heuristic:hard --red heuristic:medium --games 32 --seed 0 --plot out/demo_game.png
	$(MAKE) reward-demo

# the SPLASH pipeline at its small preset: demonstrations -> options-BC -> rollouts -> rewards -> metrics
reward-demo: $(STAMP)
	$(BIN)/splash demos generate --n 10 --seed 0 --out out/demos --no-progress
	$(BIN)/splash reward experiment --preset small --demos out/demos --out out/reward --seed 0

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/sim_throughput.py

clean:
	rm -rf $(VENV) out build *.egg-info
