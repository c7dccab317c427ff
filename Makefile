# egocp: `make reproduce` runs the study, `make test` the test suite.
# Both create .venv and install the project with the study's extras, every package at the
# version pinned in constraints.txt, when .venv is missing or pyproject.toml/constraints.txt
# changed. `make check-core` checks the library alone (pip install ., numpy and scipy).

PYTHON ?= python3
PROFILE ?= default
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.egocp-installed

# Bytecode: PYTHONDONTWRITEBYTECODE (set on CI) is not passed on to the commands below. With it,
# every process (each notebook kernel, each subprocess of the tests) compiles again every module
# it imports; without it, the first import of a module writes its bytecode and the others read
# it. So pip does not byte-compile at install (--no-compile): it compiles every file of every
# package one at a time (about 60 s of a 97 s install), where the first imports compile the
# sixth of them that is used (about 9 s).
unexport PYTHONDONTWRITEBYTECODE

.PHONY: setup test test-fast check-core reproduce bench constraints site paper clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -c constraints.txt -e ".[study,dev]"
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

check-core:
	bash .ci/core_only $(PYTHON)

reproduce: $(STAMP)
	$(BIN)/egocp reproduce --profile $(PROFILE)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_startup.py
	$(BIN)/python benchmarks/bench_geometry.py
	$(BIN)/python benchmarks/bench_render.py
	$(BIN)/python benchmarks/bench_predictors.py
	$(BIN)/python benchmarks/bench_difficulty.py

# pin the current .venv's packages (after a dependency change in pyproject.toml)
constraints: $(STAMP)
	@{ sed -n '1,4p' constraints.txt; $(BIN)/python -m pip freeze --exclude-editable | grep -v '^egocp' | \
	   sed 's/^torch==2.13.0+cpu$$/torch==2.13.0/'; } > constraints.txt.tmp && mv constraints.txt.tmp constraints.txt

site: $(STAMP)
	@test -f results/notebooks/index.ipynb || { echo "no executed notebooks in results/notebooks: run 'make reproduce' first"; exit 1; }
	@if command -v quarto >/dev/null 2>&1; then quarto render; \
	else echo "quarto is not on PATH (https://quarto.org/docs/get-started/): building the static HTML site instead"; \
	$(BIN)/python -m egocp.study.run.static_site .; fi

paper:
	@test -f paper/tables/numbers.tex || { echo "paper/tables is empty: run 'make reproduce' (or 'make reproduce PROFILE=quick') first"; exit 1; }
	@if command -v latexmk >/dev/null 2>&1; then cd paper && latexmk -pdf -interaction=nonstopmode -halt-on-error main.tex; \
	else echo "latexmk is not installed (Debian: apt-get install latexmk texlive-latex-recommended texlive-latex-extra)"; exit 1; fi

clean:
	rm -rf _site .pytest_cache .hypothesis
	cd paper && rm -f main.aux main.log main.fls main.fdb_latexmk main.out main.pdf
