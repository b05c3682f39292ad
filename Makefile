# The two commands of the README: `make demo` and `make test`.
# Each creates (or refreshes) a local virtual environment and installs what it needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test,mpi]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gelsurf run drug-release --mesh coarse --out demo-output --force
	@echo "demo written to demo-output/ (summary.json, release_*.csv, drug_release.png, VTK fields)"

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) demo-output .pytest_cache
