# Everything a fresh clone needs: `make demo`, `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow bench bench-page bench-check bench-baseline reference symbolic-build urdf clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools>=77"
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/krang-dyn demo

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

# Benchmarks: results go to benchmarks/.results/ (untracked); bench-page refreshes the committed page.
bench: $(STAMP)
	$(PY) benchmarks/run.py

bench-page: bench
	$(PY) benchmarks/page.py

bench-check: $(STAMP)
	$(PY) benchmarks/check.py

bench-baseline: $(STAMP)
	$(PY) benchmarks/check.py --update-baseline

reference: $(STAMP)
	$(PY) tests/data/make_reference.py

symbolic-build: $(STAMP)
	$(PY) -m krang.symbolic build

# Krang's URDF from krang/parameters.toml (commit the result; the tests run --check)
urdf: $(STAMP)
	$(PY) scripts/generate_urdf.py
