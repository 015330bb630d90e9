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

.PHONY: help venv test test-all figures keep-profile notebooks bench lock native readme report calibrate verify lint fmt chromium clean distclean

help:
	@echo "make figures [PROFILE=quick|full] [JOBS=1|2]  every notebook with papermill, write figures/"
	@echo "make keep-profile                  keep the last make figures run's record and replication table in data/profiles/"
	@echo "make test                          install from environment.lock if needed, run the tests (both cores)"
	@echo "make test-all                      the tests with the slow end-to-end checks"
	@echo "make calibrate                     the model-selection study (bcfrepl.selection): data/params/selected/, model_selection.json"
	@echo "make bench                         benchmarks (physics throughput, ...), printed side by side"
	@echo "make lock                          re-resolve pyproject.toml into environment.lock (hashed)"
	@echo "make native                        (re)build the C kernels in bcfrepl/native/"
	@echo "make readme                        fill the generated blocks of README.md and docs/ from figures/ and build/"
	@echo "make report                        (re)build build/report/index.html from figures/ and build/"
	@echo "make verify [AGAINST=REV]          run the quick profile twice from an empty cache, compare every table"
	@echo "make lint / make fmt               ruff check + format check / apply ruff's formatter"

# The lock is installed by uv (pinned in the lock itself, bootstrapped with pip; many times
# faster than pip), pip if uv fails. uv reads no pip.conf: the machine's folder of wheels,
# where the CPU torch of the lock lies, is passed to it when present. Bytecode is compiled at
# install (uv's --compile-bytecode, compileall for the project): where PYTHONDONTWRITEBYTECODE
# is set, as on these machines, a process could not cache it, and every python started (each
# test worker, CLI call and notebook kernel) would compile torch's sources again.
UV_FIND_LINKS := $(if $(wildcard /opt/wheels),--find-links /opt/wheels)

$(STAMP): environment.lock pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) (set PYTHON=...)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	grep -A1 '^uv==' environment.lock > $(VENV)/uv.lock.txt
	$(PY) -m pip install --quiet --require-hashes -r $(VENV)/uv.lock.txt
	$(VENV)/bin/uv pip install --quiet --compile-bytecode --python $(PY) --require-hashes $(UV_FIND_LINKS) -r environment.lock || \
	  $(PY) -m pip install --quiet --require-hashes -r environment.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m compileall -q -j 0 bcfrepl hardware
	$(PY) -c "import torch, sys; sys.exit('CUDA torch installed; the lock must pin the CPU build' if torch.version.cuda else 0)"
	$(PY) -c "from bcfrepl import native; [native.build(k, force=True) for k in ('cpg', 'cycle')]"
	$(PY) -c "from bcfrepl.fluid import plugin_library; plugin_library(force=True)"
	$(PY) -m bcfrepl.notebooks sync >/dev/null
	touch $(STAMP)

venv: $(STAMP)

native: $(STAMP)
	$(PY) -c "from bcfrepl import native; print(*(native.build(k, force=True) for k in ('cpg', 'cycle')))"
	$(PY) -c "from bcfrepl.fluid import plugin_library; print(plugin_library(force=True))"

# The browser test (tests/test_report_browser.py) needs Debian's chromium; installed here when
# missing and apt is usable (root or passwordless sudo), else that test skips and says why.
CHROMIUM := /usr/bin/chromium
chromium:
	@test -x $(CHROMIUM) || { \
	  if command -v apt-get >/dev/null && { [ "$$(id -u)" = 0 ] || sudo -n true 2>/dev/null; }; then \
	    SUDO=$$([ "$$(id -u)" = 0 ] || echo "sudo -n"); echo "installing chromium (apt-get) for the browser test ..."; \
	    DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -q chromium >/dev/null 2>&1 || \
	    { $$SUDO apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -q chromium >/dev/null; } || \
	    echo "chromium could not be installed: the browser test will skip"; \
	  else echo "no apt-get as root here: install chromium by hand, or the browser test skips"; fi; }

# Foxglove's TypeScript MCAP reader for tests/test_mcap_foxglove.py, pinned by tests/node/package-lock.json.
NODE_DEPS := tests/node/node_modules/.package-lock.json
$(NODE_DEPS): tests/node/package.json tests/node/package-lock.json
	@if command -v npm >/dev/null; then npm ci --prefix tests/node --no-audit --no-fund --loglevel=error || \
	  echo "npm ci failed: the Foxglove reader test will skip"; \
	else echo "npm missing: the Foxglove reader test will skip"; fi

# The suite in two phases (tests/conftest.py): every test that is neither slow nor timing-
# sensitive on all cores (pytest-xdist; a file sharing a module fixture stays on one worker),
# then the timing-sensitive ones alone, one at a time. Both phases run; either failing fails.
PYTEST_WORKERS ?= auto
PYTEST_PHASES = rc=0; \
	$(PY) -m pytest -q -m "$(1) and not timing" -n $(PYTEST_WORKERS) --dist loadgroup --timeout=$(2) --durations=15 || rc=$$?; \
	$(PY) -m pytest -q -m "$(1) and timing" --timeout=$(2) --durations=10 || rc=$$?; \
	exit $$rc

# The three installs (the lock, chromium by apt, the Foxglove reader by npm) run side by side:
# on a fresh machine chromium's download and unpacking is a long step of its own.
INSTALLS = $(MAKE) --no-print-directory -j3 $(STAMP) chromium $(NODE_DEPS)

test:
	@$(INSTALLS)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	@$(call PYTEST_PHASES,not slow,900)

# everything, the slow end-to-end checks included
test-all:
	@$(INSTALLS)
	@$(call PYTEST_PHASES,(slow or not slow),3600)

# JOBS=2: the TRPO notebooks as a lane beside the others (bcfrepl.notebooks.TRAINING_LANE)
JOBS ?= 2
figures: $(STAMP)
	$(PY) -m bcfrepl.notebooks run --profile $(PROFILE) --jobs $(JOBS)

# the last `make figures` run's record (build/durations.json, its profile inside) and replication
# table, kept with the code in data/profiles/: the estimate of the next run and docs/reproducibility.md read them
keep-profile:
	@prof=$$($(PY) -c "import json; print(json.load(open('build/durations.json'))['profile'])") && \
	mkdir -p data/profiles && cp build/durations.json data/profiles/durations_$$prof.json && \
	cp figures/table_replication.csv data/profiles/replication_$$prof.csv && \
	echo "kept profile $$prof in data/profiles/"

notebooks: $(STAMP)
	$(PY) -m bcfrepl.notebooks sync

calibrate: $(STAMP)
	$(PY) -m bcfrepl.selection

bench: $(STAMP)
	$(PY) -m bcfrepl.bench

report: $(STAMP)
	$(PY) -m bcfrepl.report

readme: $(STAMP)
	$(PY) scripts/update_readme.py

# Twice the quick profile's notebooks, each from an empty cache into its own directories
# under build/verify/; every CSV under figures/ compared byte for byte -> build/verify.json.
# `make verify AGAINST=REV`: this tree's tables against commit REV's instead -> build/verify_against.json.
verify: $(STAMP)
ifdef AGAINST
	$(PY) scripts/verify.py --profile $(PROFILE) --jobs $(JOBS) --against $(AGAINST)
else
	$(PY) scripts/verify.py --profile $(PROFILE) --jobs $(JOBS); rc=$$?; $(PY) -m bcfrepl.report >/dev/null; exit $$rc
endif

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

fmt: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

lock:
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) scripts/make_lock.py

clean:
	rm -rf build figures/*.png .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) bcfrepl/native/*.so data/cache
