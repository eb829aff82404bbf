# Two set-up commands for a fresh machine: `make run` and `make test`.
# Each creates .venv when missing and installs the package with what it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint typecheck clean docs notebooks

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/viscert tune --map

# The whole check: lint, types (pyright, basic), then the test suite on every core
# (pytest-xdist; --dist loadgroup: tests/conftest.py puts the tests that share a
# module-scoped fixture, such as a mission tube, in one group, computed once on one worker,
# hands out every other test on its own, slowest files first, and the order is kept:
# --no-loadscope-reorder). On a machine whose cores are busy with other work one process is
# faster: make test PYTEST_WORKERS=0
PYTEST_WORKERS ?= auto
test: lint typecheck
	$(BIN)/pytest -q -n $(PYTEST_WORKERS) --dist loadgroup --no-loadscope-reorder

# The HTML docs (API reference + the notebooks with their stored outputs), warnings as errors,
# into build/docs: open build/docs/index.html. (`make test` builds them too: tests/test_docs.py.)
docs: $(STAMP)
	$(BIN)/python reports/docs/build.py build/docs

# Re-execute every notebook and store its outputs and figures (tests/test_notebooks.py checks
# that a fresh run reproduces them). One notebook: make notebooks NB=notebooks/02_ultimate_bound.ipynb
notebooks: $(STAMP)
	$(BIN)/python tests/notebook_runner.py $(NB)

bench: $(STAMP)
	cd tests/bench && ../../$(BIN)/python bench.py

lint: $(STAMP)
	$(BIN)/ruff check .

# pyright cannot follow the import hook of the editable install (verify/ -> viscert): give it
# a link tree of the package under build/typecheck (pyproject's extraPaths) and check.
typecheck: $(STAMP)
	rm -rf build/typecheck && mkdir -p build/typecheck/viscert
	for f in verify/*; do ln -s "$$PWD/$$f" build/typecheck/viscert/; done
	ln -s "$$PWD/models" build/typecheck/viscert/models
	$(BIN)/pyright

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
