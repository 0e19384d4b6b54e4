# Two commands set everything up on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast bench venv clean mutation

$(STAMP): setup.cfg pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[field,train,env,test,view]'
	@# headless Chromium renders the field report in tests/field, and chromium-driver lets selenium drive the
	@# browser view in tests/field/view (both skipped where they cannot be installed)
	@if { ! command -v chromium || ! command -v chromedriver; } >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 \
		&& [ "$$(id -u)" = 0 ]; then export DEBIAN_FRONTEND=noninteractive; \
		apt-get install -y -q chromium chromium-driver || \
		{ apt-get update -q && apt-get install -y -q chromium chromium-driver; } || echo "chromium not installed"; fi
	touch $(STAMP)

venv: $(STAMP)

# the whole mission end to end (issue 12): `make demo [PRESET=paper] [DEMOS=dir]`; opens nothing, prints
# where out/demo/report/index.html is
PRESET ?= small
demo: $(STAMP)
	$(BIN)/splash demo --out out/demo --preset $(PRESET) $(if $(DEMOS),--demos $(DEMOS))

# the tests against the real MOOS-IvP stack run where it is named (`REAL_MOOS=DIR make test`, DIR from
# build_real_moos.sh) or on PATH; otherwise they skip and say why. Named, never guessed from nearby
# folders, so a clean clone tests the same everywhere.

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/sim_throughput.py

# mutation check (issue 15; not CI, slow): mutmut mutates splash/ctf/{game,dynamics,observation}.py and
# moos_missions/moos/{codec,db_engine}.py ([mutmut] in setup.cfg) and runs the fast tests that reach
# each mutant. `make mutation MUTANTS='moos_missions.moos.codec*'` limits it to one file's mutants;
# `.venv/bin/python -m mutmut results` lists the survivors, `... mutmut show NAME` shows one.
# Runs at nice 19 (spare CPU only). A change of the test list in setup.cfg resets every verdict, so
# tests written against a run's survivors are checked with `$(BIN)/python benchmarks/mutants_recheck.py
# FILE|MUTANT... -- TESTS...` instead (results in BENCHMARKS.md "Mutation check").
MUTANTS ?=
mutation: $(STAMP)
	$(BIN)/pip install -q -e '.[dev]'
	nice -n 19 $(BIN)/python -m mutmut run --max-children 2 $(MUTANTS)
	$(BIN)/python -m mutmut results

clean:
	rm -rf $(VENV) out build *.egg-info mutants
