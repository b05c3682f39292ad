# The two commands of the README: `make demo` and `make test` (`make test-fast` leaves out the slow tests).
# Each creates (or refreshes) a local virtual environment and installs what it needs from wheels
# only, at the versions in constraints/pythonX.Y.txt of PYTHON's version: every package,
# transitive ones too, as the suite last passed with them.  `make test-latest` tries the newest
# releases instead, and `make pins` writes that Python's file anew from them once the suite passes
# (README, "Development").  `.venv` belongs to the default python3; `make test PYTHON=python3.13`
# builds and uses `.venv-3.13` beside it.
PYTHON ?= python3
PYVER  := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')
PINNED := $(patsubst constraints/python%.txt,%,$(wildcard constraints/python*.txt))
ifeq ($(PYVER),)
ifneq ($(MAKECMDGOALS),clean)
$(error PYTHON=$(PYTHON) does not run: give one that does, by name or path (pinned: $(PINNED)))
endif
endif
SUFFIX := $(if $(filter python3,$(PYTHON)),,-$(PYVER))
VENV   := .venv$(SUFFIX)
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LATEST := .venv-latest$(SUFFIX)
PINS   := constraints/python$(PYVER).txt
# MUMPS where python-mumps has a wheel (CPython 3.11), PARDISO (py-mkl-pardiso) everywhere
EXTRAS := test,mpi,mumps,pardiso
# nothing is built from source: a pin without a wheel for this Python stops the install
WHEELS := --only-binary=:all:
# The PETSc route (docs/mpi.md): Debian's PETSc (MUMPS, hypre) and Open MPI under Debian's Python;
# of Debian's Python packages only petsc4py and mpi4py, linked into PETSC_DEBIAN (with Debian's
# FEniCSx in sight, ngsPETSc imports its FEniCSx part and fails); the pip packages beside them;
# ngsPETSc without its dependencies, which would build petsc4py.
PETSC_PYTHON := /usr/bin/python3
PETSC_PINS  := constraints/python$(shell $(PETSC_PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null).txt
PETSC_VENV  := .venv-petsc
PETSC_STAMP := $(PETSC_VENV)/.installed
PETSC_DEBIAN := $(PETSC_VENV)/debian
DEBIAN_PETSC := python3-petsc4py python3-mpi4py
NGSPETSC    := ngspetsc==0.3.0
# Open MPI refuses root and more ranks than cores unless told (CI runs as root on 2 cores).
OPEN_MPI_ENV := OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1

.PHONY: demo lint test test-fast test-petsc test-latest pins bench clean

$(STAMP): pyproject.toml $(PINS)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet $(WHEELS) --constraint $(PINS) --upgrade pip
	$(BIN)/pip install --quiet $(WHEELS) --constraint $(PINS) -e ".[$(EXTRAS)]"
	touch $(STAMP)

# A Python without its pins file stops here rather than install versions the suite never passed with.
constraints/python%.txt:
	@echo "No pins for Python $* ($@); pinned are: $(PINNED)." >&2
	@echo "make test-latest PYTHON=$(PYTHON) runs the suite on the newest releases; make pins PYTHON=$(PYTHON) writes $@ once it passes." >&2
	@exit 1

demo: $(STAMP)
	$(BIN)/gelsurf run drug-release --mesh coarse --out demo-output --force
	@echo "demo written to demo-output/ (summary.json, release_*.csv, drug_release.png, VTK fields)"

# ruff (pyproject.toml [tool.ruff]); `make test` runs it first, so CI does
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

# the suite on every core (pytest-xdist; a module's tests stay on one worker, sharing its fixtures)
test: lint
	$(BIN)/python -m pytest -q -n auto --dist loadscope

# the suite without the tests marked slow: about two minutes on two cores (CI's check of a second Python)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadscope -m "not slow"

# The MPI tests on the PETSc route: distributed MUMPS, no rank gathering the tangent (apt needs root).
$(PETSC_STAMP): pyproject.toml $(PETSC_PINS) Makefile
	dpkg -s $(DEBIAN_PETSC) >/dev/null 2>&1 || { apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(DEBIAN_PETSC) >/dev/null; }
	rm -rf $(PETSC_VENV)
	$(PETSC_PYTHON) -m venv $(PETSC_VENV)
	mkdir $(PETSC_DEBIAN)
	petsc_py="$$(ls -d /usr/lib/petscdir/petsc*/*-real/lib/python3/dist-packages | head -n 1)" && \
	  ln -s "$$petsc_py"/petsc4py "$$petsc_py"/petsc4py-*.egg-info \
	  /usr/lib/python3/dist-packages/mpi4py /usr/lib/python3/dist-packages/mpi4py-*.egg-info $(PETSC_DEBIAN)/
	echo "$(abspath $(PETSC_DEBIAN))" \
	  > "$$($(PETSC_VENV)/bin/python -c 'import site; print(site.getsitepackages()[0])')/debian.pth"
	$(PETSC_VENV)/bin/pip install --quiet $(WHEELS) --constraint $(PETSC_PINS) --upgrade pip
	$(PETSC_VENV)/bin/pip install --quiet $(WHEELS) --constraint $(PETSC_PINS) -e ".[test,mumps,pardiso]"
	$(PETSC_VENV)/bin/pip install --quiet $(WHEELS) --no-deps $(NGSPETSC)
	$(PETSC_VENV)/bin/python -c "import petsc4py.PETSc, mpi4py.MPI, ngsPETSc"
	touch $@

test-petsc: $(PETSC_STAMP)
	$(OPEN_MPI_ENV) $(PETSC_VENV)/bin/python -m pytest -q -n auto --dist loadscope tests/test_mpi.py tests/test_petsc.py \
	  tests/test_petsc_environment.py

# The newest releases with wheels for PYTHON that pyproject.toml admits, in an environment of their own.
test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet $(WHEELS) --upgrade pip
	$(LATEST)/bin/pip install --quiet $(WHEELS) -e ".[$(EXTRAS)]"
	$(LATEST)/bin/python -m pytest -q -n auto --dist loadscope

# New pins for PYTHON's version: the versions of test-latest, written only if the suite passed with them.
pins: test-latest
	mkdir -p constraints
	$(LATEST)/bin/pip freeze --all --exclude-editable --exclude setuptools --exclude wheel > $(PINS).new
	mv $(PINS).new $(PINS)
	@echo "$(PINS) written; commit it with the change that needed it"

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf .venv .venv-3.* .venv-latest .venv-latest-3.* $(PETSC_VENV) demo-output .pytest_cache
