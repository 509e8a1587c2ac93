# One entry point for a fresh machine: `make reproduce` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PROFILE ?= default

.PHONY: reproduce test benchmark mutation lock book clean

$(STAMP): environment.lock pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r environment.lock
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

## Set up, generate data, extract features, train, evaluate, and build the site (profile: default).
reproduce: $(STAMP)
	$(BIN)/timid reproduce --profile $(PROFILE)

## Set up, lint (ruff: [tool.ruff] in pyproject.toml) and run the test suite (benchmarks excluded;
## run them with `make benchmark`).
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -m "not benchmark"

## Speed targets and the cost model's unit costs (tests/benchmarks): results into
## outputs/benchmarks.json, then the book's performance page (book/performance.md, with
## book/tables/unit_costs.json) and cost-model page (book/cost_model.md) from them, also when a
## target is missed.
benchmark: $(STAMP)
	$(BIN)/python -m pytest -m benchmark tests/benchmarks -s; status=$$?; \
	  $(BIN)/python -m timid.benchmarks && $(BIN)/python -m timid.costs && exit $$status

## Mutation testing of the core modules ([tool.mutmut] in pyproject.toml; slow, not in CI):
## the score per module and every surviving mutant. One OpenMP thread: mutmut forks a child per
## mutant from a process that has run torch, and a child forked with OpenMP's thread pool alive
## waits forever on the pool's lock (the mutant then reads as a timeout, a false kill).
mutation: $(STAMP)
	OMP_NUM_THREADS=1 nice -n 15 $(BIN)/mutmut run --max-children $${MUTATION_JOBS:-2}
	$(BIN)/python tests/mutation_report.py

## Rebuild the site from notebooks that were already executed.
book: $(STAMP)
	$(BIN)/timid reproduce --profile $(PROFILE) --book-only

## Re-resolve environment.lock from pyproject.toml with pip-tools.
lock:
	$(PYTHON) -m venv /tmp/timid-lock && /tmp/timid-lock/bin/pip install --quiet pip-tools
	/tmp/timid-lock/bin/pip-compile --allow-unsafe --extra dev --strip-extras \
	  --no-emit-index-url --no-emit-find-links -o environment.lock pyproject.toml

clean:
	rm -rf $(VENV) _build book/notebooks
