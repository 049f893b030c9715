# Two entry points (see README): `make train` and `make test`. Both create .venv on a fresh machine.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: system train test clean

# Headless rendering (EGL / OSMesa) for figures and videos; needs root, skipped when present.
system:
	@dpkg -s libegl1 libgl1-mesa-dri libosmesa6 >/dev/null 2>&1 || \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-upgrade libegl1 libgl1-mesa-dri libosmesa6)

$(BIN)/activate: pyproject.toml
	$(PY) -m venv $(VENV)
	# torch first and pinned: a CPU build of exactly this version is what the machines carry.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[test]'
	touch $(BIN)/activate

train: system $(BIN)/activate
	$(BIN)/python scripts/train.py

# One pytest worker per core (pytest-xdist); a test file's tests stay on one worker (module fixtures).
test: system $(BIN)/activate
	$(BIN)/python -m pytest -q -n auto --dist loadfile tests

clean:
	rm -rf $(VENV)
