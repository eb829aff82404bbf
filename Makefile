# Two set-up commands for a fresh machine: `make run` and `make test`.
# Each creates .venv when missing and installs the package with what it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint typecheck clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/viscert tune --map

test: $(STAMP)
	$(BIN)/pytest -q

bench: $(STAMP)
	cd tests/bench && ../../$(BIN)/python bench.py

lint: $(STAMP)
	$(BIN)/ruff check .

# pyright cannot follow the import hook of the default editable install (verify/ -> viscert):
# install once in strict mode (a link tree under build/), check, then restore the default.
typecheck: $(STAMP)
	$(BIN)/python -m pip install --quiet --no-deps -e . --config-settings editable_mode=strict
	$(BIN)/pyright; status=$$?; \
	$(BIN)/python -m pip install --quiet --no-deps -e .; exit $$status

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
