# bcfrepl: every entry point a user needs. `make figures` and `make test` create .venv
# from environment.lock on first use; nothing else is needed by hand.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.bcfrepl-installed
PROFILE ?= quick
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: help venv test test-all figures notebooks bench lock native readme report calibrate clean distclean

help:
	@echo "make figures [PROFILE=quick|full]  run every notebook with papermill, write figures/"
	@echo "make test                          install from environment.lock if needed, run the tests"
	@echo "make calibrate                     the model-selection study (bcfrepl.select): data/params/selected/, model_selection.json"
	@echo "make bench                         benchmarks (physics throughput, ...), printed side by side"
	@echo "make lock                          re-resolve pyproject.toml into environment.lock (hashed)"
	@echo "make native                        (re)build the C kernels in bcfrepl/native/"
	@echo "make readme                        fill README.md's generated tables from figures/ and build/bench.json"

$(STAMP): environment.lock pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) (set PYTHON=...)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --require-hashes -r environment.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -c "import torch, sys; sys.exit('CUDA torch installed; the lock must pin the CPU build' if torch.version.cuda else 0)"
	$(PY) -c "from bcfrepl import native; [native.build(k, force=True) for k in ('cpg', 'cycle')]"
	$(PY) -c "from bcfrepl.fluid import plugin_library; plugin_library(force=True)"
	$(PY) -m bcfrepl.notebooks sync >/dev/null
	touch $(STAMP)

venv: $(STAMP)

native: $(STAMP)
	$(PY) -c "from bcfrepl import native; print(*(native.build(k, force=True) for k in ('cpg', 'cycle')))"
	$(PY) -c "from bcfrepl.fluid import plugin_library; print(plugin_library(force=True))"

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow" --timeout=900

test-all: $(STAMP)
	$(PY) -m pytest -q --timeout=3600

figures: $(STAMP)
	$(PY) -m bcfrepl.notebooks run --profile $(PROFILE)

notebooks: $(STAMP)
	$(PY) -m bcfrepl.notebooks sync

calibrate: $(STAMP)
	$(PY) -m bcfrepl.select

bench: $(STAMP)
	$(PY) -m bcfrepl.bench

report: $(STAMP)
	$(PY) -m bcfrepl.report

readme: $(STAMP)
	$(PY) scripts/update_readme.py

lock:
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) scripts/make_lock.py

clean:
	rm -rf build figures/*.png .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) bcfrepl/native/*.so data/cache
