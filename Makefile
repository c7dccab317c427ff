# egocp: `make reproduce` runs the study, `make test` the test suite.
# Both create .venv and install the project when it is missing or pyproject.toml changed.

PYTHON ?= python3
PROFILE ?= default
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.egocp-installed

.PHONY: setup test test-fast reproduce bench site paper clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

reproduce: $(STAMP)
	$(BIN)/egocp reproduce --profile $(PROFILE)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_geometry.py
	$(BIN)/python benchmarks/bench_render.py
	$(BIN)/python benchmarks/bench_predictors.py
	$(BIN)/python benchmarks/bench_difficulty.py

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
