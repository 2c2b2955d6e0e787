# Set-up and everyday commands. `make demo` and `make test` are all a fresh machine needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow test-stress bench bench-full bench-ab lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# out/reproduce is the demo's own folder: a second `make demo` overwrites it (--force), from the
# Numba cache
demo: $(STAMP)
	$(BIN)/twinlift reproduce --out out/reproduce --force

# two pytest workers (pytest-xdist), one test file each at a time; they share the Numba cache
# (twinlift/_numba_cache.py serialises its writes)
TEST_WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test: $(STAMP)
	$(PYTEST) --durations=25

# the studies marked slow (each has a fast test of the same property in `make test`)
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# `make test` while two busy loops occupy two cores, STRESS_RUNS times in a row (stops at the
# first failure). The loops are killed by pid on every exit (success, failure, Ctrl-C); the exit
# code is the suite's.
STRESS_RUNS ?= 1
test-stress: $(STAMP)
	@$(BIN)/python -c "while True: pass" & b1=$$!; \
	$(BIN)/python -c "while True: pass" & b2=$$!; \
	trap 'kill $$b1 $$b2 2>/dev/null; wait $$b1 $$b2 2>/dev/null' EXIT; \
	trap 'exit 130' INT; trap 'exit 143' TERM; \
	status=0; i=1; \
	while [ $$i -le $(STRESS_RUNS) ]; do \
		if $(PYTEST); then \
			echo "stress run $$i/$(STRESS_RUNS): passed"; \
		else \
			status=$$?; echo "stress run $$i/$(STRESS_RUNS): failed"; break; \
		fi; \
		i=$$((i + 1)); \
	done; \
	exit $$status

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py --quick
	$(BIN)/python benchmarks/bench_startup.py

# old commit against the working tree, interleaved (make bench-ab BASE=<rev>, default HEAD~1)
BASE ?= HEAD~1
bench-ab: $(STAMP)
	$(BIN)/python benchmarks/bench_ab.py --base $(BASE)

bench-full: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) out build src/*.egg-info
