# The two commands of the README: `make demo` and `make test`. Both create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench bench-readme clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test,all]"
	# byte-compile maresim once: where PYTHONDONTWRITEBYTECODE is set, every command would compile it again
	$(BIN)/python -m compileall -q src > /dev/null
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/maresim run --out runs/tour

# Two pytest-xdist workers (a machine of 2 cores), each given whole test files (--dist loadfile) so that a file's
# module fixtures fly once; tests/conftest.py warms the numba cache before the workers start.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

bench: $(STAMP)
	$(BIN)/maresim bench

# Regenerate the README's benchmark table (about eight minutes: it includes a sweep of 1,000 runs, the endurance runs and the
# cold compile).
bench-readme: $(STAMP)
	$(BIN)/maresim bench --sweep-runs 1000 --readme README.md

clean:
	rm -rf $(VENV) runs build dist src/*.egg-info
