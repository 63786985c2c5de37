# tnmjx: two commands do everything on a fresh machine.
#   make run    the main job
#   make test   the default test run
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# test processes (pytest-xdist, one file per process at a time): the cores, at most 4 (each process holds its own
# JAX compilations); TEST_WORKERS=0 runs them in one process
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ $$n -gt 4 ] && n=4; echo $$n)
PYTEST := $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

.PHONY: run test test-slow lint models bench setup system clean

run: setup
	MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa $(PY) -m tnmjx.cli main

test: setup
	MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa $(PYTEST)

test-slow: setup
	MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa $(PYTEST) -m slow

lint: setup
	$(VENV)/bin/ruff check tnmjx studies tests benchmarks

models: setup
	$(PY) -m tnmjx.cli models

setup: system $(STAMP)

# Debian packages for video encoding and off-screen rendering, installed only when missing.
system:
	@missing=""; \
	command -v ffmpeg >/dev/null 2>&1 || missing="$$missing ffmpeg"; \
	ldconfig -p 2>/dev/null | grep -q libOSMesa || missing="$$missing libosmesa6"; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[dev,dist]"
	touch $(STAMP)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
