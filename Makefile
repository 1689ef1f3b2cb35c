# Two commands on a fresh machine: `make demo` (main job) and `make test` (test suite).
# Each creates .venv and installs what it needs first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint reproduce bench campaigns tables chromium clean

DEMO_STAMP := $(VENV)/.installed-demo

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# The tests (and benchmarks, reproduction, campaigns) need every extra; the demo physics and the camera.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	$(BIN)/softprio compile
	touch $(STAMP)

$(DEMO_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[physics,camera]'
	$(BIN)/softprio compile
	touch $(DEMO_STAMP)

install: $(STAMP)

demo: $(DEMO_STAMP)
	$(BIN)/softprio run paper-static --method qp --out runs/demo/paper-static-qp
	$(BIN)/softprio run paper-static --method fixed --out runs/demo/paper-static-fixed
	$(BIN)/softprio run paper-static-improved --method qp --out runs/demo/paper-static-improved-qp
	$(BIN)/softprio run ur5-static-torque --method qp --out runs/demo/ur5-static-torque-qp
	$(BIN)/softprio run talos-static --method qp --out runs/demo/talos-static-qp
	$(BIN)/softprio run paper-dynamic-obstacle-camera --out runs/demo/paper-dynamic-obstacle-camera-qp
	@echo "figures and summaries in runs/demo/"
	@echo "to run softprio from this shell: source $(VENV)/bin/activate"

reproduce: $(STAMP)
	$(BIN)/softprio reproduce --out reproduction
	$(BIN)/softprio camera figure paper-dynamic-obstacle-camera --at 2.6 --duration 10 --out reproduction/camera/paper-dynamic-obstacle-camera.png --quiet
	$(BIN)/softprio tables

bench: $(STAMP)
	$(BIN)/softprio bench --out benchmarks/results
	$(BIN)/softprio tables

# Regenerates every committed campaign from scratch (a few hours on 2 cores: the learned baselines and BO dominate).
CAMPAIGNS := static-placements static-placements-whole-arm torque-placements panda-placements \
	talos-placements whole-arm-moving moving-obstacle moving-target cell-placements camera-moving-obstacle
campaigns: $(STAMP)
	for c in $(CAMPAIGNS); do $(BIN)/softprio campaign $$c --out campaigns/$$c --workers 2 --fresh --quiet || exit 1; done
	$(BIN)/softprio campaign campaigns --overview
	$(BIN)/softprio tables

# Rewrites the measured tables of README.md and docs/ from the committed results (no run).
tables: $(STAMP)
	$(BIN)/softprio tables

lint: $(STAMP)
	$(BIN)/ruff check .

# The browser test needs Debian's Chromium; install it when missing (it skips, saying why, if that fails).
chromium:
	@command -v chromium >/dev/null 2>&1 || { apt-get install -y -q chromium >/dev/null 2>&1 || \
	  { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1; } || \
	  echo "could not install chromium: the headless-browser test will be skipped"; }

test: $(STAMP) chromium
	$(BIN)/ruff check .
	$(BIN)/pytest -q --durations=15

clean:
	rm -rf $(VENV) runs .pytest_cache
