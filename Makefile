# Newcomer commands: `make demo` and `make test`. Both create .venv/ and install from nothing.
# `make test` is the fast tier (no ROS graph, no build: minutes); `make test-all` is every test (CI).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

# DDS stays on this machine; each make invocation gets its own domain unless one is given.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
# Domains 1-101 keep Fast DDS ports below Linux's ephemeral range; tests take free ones of their own.
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 101 + 1 )))

.PHONY: install demo test test-all bench clean

# The fast tier: tests marked neither ros, slow nor packaging (test/conftest.py gives the marks by file).
FAST := not ros and not slow and not packaging

install: $(STAMP)

# Bytecode: with PYTHONDONTWRITEBYTECODE set (many container images set it) no .pyc is ever written, and
# every process compiles each module it imports from source again: about 2 s of each process start here
# (numba, numpy, scipy, rclpy, ...). The install compiles the environment and the package itself once,
# on every core (about 13 s on 2; pip's own compile, one module at a time, took 20), and what make runs
# may write what is missing.
unexport PYTHONDONTWRITEBYTECODE

$(STAMP): setup.py requirements-ros.txt requirements-dev.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --no-compile -r requirements-ros.txt -r requirements-dev.txt -e .
	$(PY) -m compileall -q -j 0 $$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])') evarobot_lowlevel > /dev/null
	touch $(STAMP)

demo: install
	$(VENV)/bin/evarobot demo --out $(OUT)/demo

# The fast tier runs on TEST_JOBS processes (pytest-xdist), a file's tests in one of them. Three on the
# 2-core machine: its tests wait on child processes a good share of the time (4 min 9 s against 5 min 27 s).
TEST_JOBS ?= 3

test: install
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "$(FAST)" test

# Every tier: the fast one side by side as above, then the ROS graph, slow and packaging tests one at a time
# (live graphs on 2 cores keep their timing only alone).
test-all: install
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "$(FAST)" test
	$(PY) -m pytest -q -m "not ($(FAST))" test

bench: install
	$(PY) bench/run.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info
