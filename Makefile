# Two-command entry: `make run` and `make test`. Both create the repo's .venv if missing
# (reused if present) and install the pinned requirements plus this package into it.
#
# The package is installed with `pip install -e . --no-deps` (a PEP 660 editable wheel):
# pip puts the console scripts (bslip, bslip-simulator, ...) into .venv/bin and ignores
# setup.cfg's [develop]/[install] script dirs, which only matter for colcon builds
# (`ros2 run bslip_ros <exe>` looks in <prefix>/lib/bslip_ros).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.bslip_ros-installed

# Never prompt (CI has no stdin); quiet the root-user warning under CI.
export PIP_NO_INPUT := 1
export PIP_DISABLE_PIP_VERSION_CHECK := 1
export PIP_ROOT_USER_ACTION := ignore
export MPLBACKEND ?= Agg

.PHONY: help venv run test test-loaded workspace lint bench clean distclean

help:
	@echo "make run    - set up .venv if needed, then run the project's main job"
	@echo "make test   - set up .venv if needed, then ruff check + the whole pytest suite"
	@echo "make test-loaded - the same suite with two busy loops taking the idle CPU (CI-like)"
	@echo "make workspace - only the ROS workspace checks (rosdep keys, colcon build/test, launch files)"
	@echo "make bench  - set up .venv if needed, then run every bench/*.py"
	@echo "make clean  - remove build/test caches (keeps .venv); make distclean also removes .venv"

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(BIN)/python || { echo "creating $(VENV) with $$($(PYTHON) --version)"; \
	    $(PYTHON) -m venv $(VENV); }
	@echo "installing requirements.txt + bslip_ros (editable) into $(VENV) (about 1 min when new)"
	$(BIN)/python -m pip install -qq -r requirements.txt
	$(BIN)/python -m pip install -qq --no-deps -e .
	@test -x $(BIN)/bslip || { echo "error: 'pip install -e .' put no console scripts into $(BIN)"; exit 1; }
	@echo "compiling the numerical kernel once (Numba, cached; about 1 min when new)"
	$(BIN)/python -m bslip_ros.warmup
	@touch $@

run: $(STAMP)
	@# simulator + controller + analyzer (bslip-bringup) for the default walker (A, beta0 = 0.05,
	@# BO, lockstep), 10 strides in real time; prints the periodic solution and the walking radius
	@# measured from the stride poses vs the model's; the analyzer's bag goes to bags/.
	$(BIN)/bslip-bringup --strides 10 --ros-args --params-file config/walker.yaml

lint: $(STAMP)
	$(BIN)/ruff check .

# pytest exits 5 when it collects no tests; make treats that (like any non-zero status) as failure.
test: lint
	$(BIN)/pytest

# The suite on a busy machine: two busy loops (one per core here) run beside pytest, as other
# jobs do on a shared CI runner. Every test must still pass: tests assert model time, or rates
# relative to the load they measure, never an idle machine's timing. .ci/run stays `make test`.
test-loaded: lint
	@$(PYTHON) -c 'while True: pass' & p1=$$!; $(PYTHON) -c 'while True: pass' & p2=$$!; \
	trap "kill $$p1 $$p2 2>/dev/null" EXIT; \
	echo "test-loaded: busy loops $$p1 $$p2 running beside the suite"; \
	$(BIN)/pytest

# Part of `make test` too: rosdep resolves package.xml offline against the rosdistro snapshot,
# colcon builds and tests a copy of the package in a temporary workspace, the installed
# bringup walks 3 strides, the launch files name only installed things (~30 s).
workspace: $(STAMP)
	$(BIN)/pytest test/test_workspace.py

bench: $(STAMP)
	@shopt -s nullglob; files=(bench/*.py); \
	if [ $${#files[@]} -eq 0 ]; then echo "make bench: no bench/*.py yet"; exit 0; fi; \
	for f in "$${files[@]}"; do echo "== $$f"; $(BIN)/python "$$f"; done

clean:
	rm -rf build install log *.egg-info .pytest_cache .ruff_cache
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf $(VENV)
