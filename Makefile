# The two commands of the README: `make demo` and `make test`.
# Each creates (or refreshes) a local virtual environment and installs what it needs, at
# the versions in constraints.txt: every package, transitive ones too, as the suite last
# passed with them.  `make test-latest` tries the newest releases instead, and `make pins`
# writes constraints.txt anew from them once the suite passes (README, "Development").
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LATEST := .venv-latest
PINS   := constraints.txt

.PHONY: demo test test-latest pins bench clean

$(STAMP): pyproject.toml $(PINS)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --constraint $(PINS) --upgrade pip
	$(BIN)/pip install --quiet --constraint $(PINS) -e ".[test,mpi,mumps]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gelsurf run drug-release --mesh coarse --out demo-output --force
	@echo "demo written to demo-output/ (summary.json, release_*.csv, drug_release.png, VTK fields)"

# the suite on every core (pytest-xdist; a module's tests stay on one worker, sharing its fixtures)
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadscope

# The newest releases that pyproject.toml admits, in an environment of their own.
test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet --upgrade pip
	$(LATEST)/bin/pip install --quiet -e ".[test,mpi,mumps]"
	$(LATEST)/bin/python -m pytest -q -n auto --dist loadscope

# New pins: the versions of test-latest, written only if the suite passed with them.
pins: test-latest
	$(LATEST)/bin/pip freeze --all --exclude-editable --exclude setuptools --exclude wheel > $(PINS).new
	mv $(PINS).new $(PINS)
	@echo "$(PINS) written; commit it with the change that needed it"

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) $(LATEST) demo-output .pytest_cache
