# Set-up and everyday jobs. Each target installs what it needs into .venv on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup demo test test-all lint format api-docs bench clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' || { echo "Python >= 3.10 required"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# constraints.txt pins the CPU build of PyTorch (torch==2.13.0) and every other version for development
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the package with its dev extras

demo: $(STAMP)  ## run the main job on its embedded defaults
	$(BIN)/powder-codesign demo

test: $(STAMP)  ## run the test suite (both cores; the slow tests are left out)
	$(BIN)/python -m pytest -n 2 --dist loadfile

test-all: $(STAMP)  ## the whole suite, the slow tests included
	$(BIN)/python -m pytest -n 2 --dist loadfile -m "slow or not slow"

api-docs: $(STAMP)  ## the API reference from the docstrings (pdoc) in docs/api/; fails on any warning
	$(BIN)/python scripts/api_docs.py --out docs/api

lint: $(STAMP)
	$(BIN)/ruff check .

format: $(STAMP)
	$(BIN)/ruff format .

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
	# numba's cache does not see a change in another module's jitted function (pairs.py called from kernels.py)
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete
