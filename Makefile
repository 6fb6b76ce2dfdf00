# Everything a fresh clone needs: `make demo`, `make test`; and `make lint`, `make docs` (CI runs all of them).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# uv installs into the venv: parallel downloads and a cache, a fresh install in a fraction of pip's time.
# It lives in $(VENV)/uv; the venv itself has no pip (`$(UV) pip install --python $(PY) ...` adds packages).
UV := $(VENV)/uv/bin/uv
INSTALL := $(UV) pip install --python $(PY)
STAMP := $(VENV)/.installed
# One BLAS thread: the matrices here are small, and on a 2-core machine threaded OpenBLAS made one
# 230 x 226 SVD (identification's consistency step) 2.5 times slower, 30 times when the machine was busy.
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: demo test test-slow lint docs pages bench bench-page bench-check bench-baseline reference symbolic-build urdf clean

$(UV):
	@echo "Creating $(VENV) and bringing uv, the installer of the steps below"
	$(PYTHON) -m venv --without-pip $(VENV)
	$(PYTHON) -m pip install --quiet --root-user-action=ignore --target $(VENV)/uv uv

# The demo's own set: krang-dyn and its dependencies, no extra; the install compiles the edge.
$(VENV)/.demo: pyproject.toml setup.py krang_dyn/model/_edge.c | $(UV)
	@echo "Installing krang-dyn (editable) and the demo's dependencies (Pinocchio, NumPy, SciPy, matplotlib, meshcat)"
	$(INSTALL) -e .
	touch $@

# The tests' set: every extra but the docs tools.
$(STAMP): pyproject.toml setup.py krang_dyn/model/_edge.c | $(UV)
	@echo "Installing krang-dyn (editable) with the test set: every extra but the docs tools"
	$(INSTALL) --quiet -e '.[test]'
	touch $(STAMP)

$(VENV)/.lint: $(STAMP)
	$(INSTALL) --quiet -e '.[lint]'
	touch $@

# The benchmarks' peers (MuJoCo, benchmarks/peers.py): the bench extra, not part of the tests' set.
$(VENV)/.bench: $(STAMP)
	$(INSTALL) --quiet -e '.[bench]'
	touch $@

$(VENV)/.docs: $(STAMP)
	$(INSTALL) --quiet -e '.[docs]'
	touch $@

demo: $(VENV)/.demo
	$(VENV)/bin/krang-dyn demo

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

# ruff (style, docstrings), mypy (types), import-linter (the layers, no cycles); configured in pyproject.toml.
lint: $(VENV)/.lint
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports --no-cache

# The documentation site, warnings as errors; the examples in examples/ run while it builds.
docs: $(VENV)/.docs
	$(PY) -m sphinx -W --keep-going -b html docs docs/_build/html

# The pages of docs/ whose figures are measured (tests/package/test_generated_pages.py checks them); the sweeps
# page from its committed table (python scripts/write_sweeps_page.py runs the 200-run sweep again).
pages: $(STAMP)
	$(PY) scripts/write_balance_page.py
	$(PY) scripts/write_sweeps_page.py --from-table
	$(VENV)/bin/krang-dyn wbc --scenario all --no-html --output output/wbc-docs --update-doc docs/whole-body-control.md
	$(VENV)/bin/krang-dyn wbc --robot upkie --scenario crouch-drive --no-html --output output/wbc-docs --update-doc docs/whole-body-control.md
	$(PY) scripts/write_plan_figure.py --scenario drive

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache docs/_build docs/gallery docs/api/generated
	rm -f krang_dyn/model/_edge.*.so

# Benchmarks: results go to benchmarks/.results/ (untracked); bench-page refreshes the committed page.
bench: $(VENV)/.bench
	$(PY) benchmarks/run.py

bench-page: bench
	$(PY) benchmarks/page.py

bench-check: $(VENV)/.bench
	$(PY) benchmarks/check.py

bench-baseline: $(VENV)/.bench
	$(PY) benchmarks/check.py --update-baseline

reference: $(STAMP)
	$(PY) tests/data/make_reference.py

symbolic-build: $(STAMP)
	$(PY) -m krang.symbolic build

# Krang's URDF from krang/parameters.toml (commit the result; the tests run --check)
urdf: $(STAMP)
	$(PY) scripts/generate_urdf.py
