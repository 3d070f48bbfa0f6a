# One-command set-up and the project's two main commands (see README.md).
#   make run    - set up if needed, then run the main job
#   make test   - set up if needed, then run the whole test suite
#   make setup  - only the set-up: .venv with pinned deps, af_hemo_msgs built into it, this package
#   make setup-test - also what only the tests need: Debian's chromium (the monitor page's browser test)
# Re-running is fast: every step is guarded by a stamp file that depends on its inputs.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
BUILD  := build
MSG_SOURCES := $(wildcard msg_defs/msg/*.msg msg_defs/srv/*.srv) msg_defs/CMakeLists.txt msg_defs/package.xml

.PHONY: setup setup-test run test lock clean benchmark
.DEFAULT_GOAL := run

setup: $(VENV)/.stamp-package

$(VENV)/.stamp-deps: requirements.lock
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip==24.3.1" "setuptools==75.6.0" "wheel==0.45.1"
	$(PY) -m pip install --quiet -r requirements.lock
	@touch $@

# The interface package, built with plain CMake against the ROS wheels in the venv.
$(VENV)/.stamp-msgs: $(VENV)/.stamp-deps $(MSG_SOURCES)
	rm -rf $(BUILD)/msgs && mkdir -p $(BUILD)
	VENV_ABS=$$(cd $(VENV) && pwd); \
	cmake -S msg_defs -B $(BUILD)/msgs -DCMAKE_INSTALL_PREFIX=$$VENV_ABS \
	      -DCMAKE_PREFIX_PATH=$$VENV_ABS -DPython3_EXECUTABLE=$$VENV_ABS/bin/python \
	      -DBUILD_TESTING=OFF -Wno-dev > $(BUILD)/msgs.log 2>&1 || { cat $(BUILD)/msgs.log; exit 1; }
	cmake --build $(BUILD)/msgs -j2 >> $(BUILD)/msgs.log 2>&1 || { cat $(BUILD)/msgs.log; exit 1; }
	cmake --install $(BUILD)/msgs >> $(BUILD)/msgs.log 2>&1 || { cat $(BUILD)/msgs.log; exit 1; }
	@touch $@

$(VENV)/.stamp-package: $(VENV)/.stamp-msgs setup.py setup.cfg package.xml
	$(PY) -m pip install --quiet --no-deps --no-build-isolation --use-pep517 -e .
	@touch $@

run: setup
	$(VENV)/bin/af-hemo run

test: setup-test
	$(PY) -m pytest

# playwright cannot download its browsers here: the page test drives Debian's chromium by path.
# Skipped when a chromium is already installed; apt needs root (or sudo).
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
setup-test: setup
	@command -v chromium >/dev/null || { \
	  echo "installing Debian's chromium for the browser test (apt)"; \
	  $(SUDO) apt-get update -qq && \
	  $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	      chromium fonts-dejavu-core >/dev/null; }

benchmark: setup
	$(PY) benchmarks/bench_model.py

# Re-resolve the pinned set from requirements.in (needs the package registry).
lock:
	rm -rf $(BUILD)/lock-venv && $(PYTHON) -m venv $(BUILD)/lock-venv
	$(BUILD)/lock-venv/bin/pip install --quiet -r requirements.in
	$(BUILD)/lock-venv/bin/python scripts/freeze_lock.py > requirements.lock

clean:
	rm -rf $(BUILD) $(VENV) *.egg-info
