# Every target that needs Python depends on .venv/.installed, which creates the
# virtual environment and installs the pinned dependencies from PyPI.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= runs/default

.PHONY: run test test-tools lint fmus bench reproduce sweep train-ei clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# setuptools' notice that an editable install imports from this folder is what we want.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	PYTHONWARNINGS="ignore:Editable installation:UserWarning" \
	    $(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

run: fmus
	$(BIN)/lidar-esc run scenarios/default.yaml --out $(OUT) --overwrite

# One test process per core (pytest-xdist); a module's tests stay together (shared fixtures).
test: fmus test-tools
	$(BIN)/python -m pytest -n auto --dist loadfile

# valgrind (tests/test_c_host_valgrind.py) and headless chromium (tests/test_live_browser.py, driven
# by playwright through the system browser) from Debian where they are missing; where they
# cannot be installed (no root, no apt-get) those tests skip and say why.
APT = $(if $(filter 0,$(shell id -u)),,sudo -n) env DEBIAN_FRONTEND=noninteractive apt-get
test-tools:
	@for tool in valgrind chromium; do command -v $$tool >/dev/null || { $(APT) install -y \
	  -qq $$tool || { $(APT) update -qq && $(APT) install -y -qq $$tool; }; } >/dev/null 2>&1 \
	  || echo "$$tool: not installed"; done

fmus: $(VENV)/.installed
	$(BIN)/lidar-esc build-fmus --out build/fmus
	$(BIN)/lidar-esc build-fmus --fmi-version 3 --out build/fmus3

reproduce: fmus
	$(BIN)/lidar-esc reproduce --out reports/chapter5

sweep: fmus
	$(BIN)/lidar-esc sweep scenarios/sweeps/robustness.yaml --out runs/sweeps/robustness

bench: fmus
	$(BIN)/python -m lidar_esc.bench

lint: $(VENV)/.installed
	$(BIN)/ruff check models cosim fmus lidar_esc tests scenarios examples

train-ei: $(VENV)/.installed
	$(BIN)/lidar-esc train-ei --seed 0 --out models/data/ei_mlp.json

clean:
	rm -rf $(VENV) build runs .pytest_cache
