# egocp: `make reproduce` runs the study, `make test` the test suite.
# Both create .venv and install the project with the study's extras, every package at the
# version pinned in constraints.txt, when .venv is missing or pyproject.toml/constraints.txt
# changed. `make check-core` checks the library alone (pip install ., numpy and scipy).

PYTHON ?= python3
PROFILE ?= default
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.egocp-installed

# The installed packages are byte-compiled after pip, on every core: PYTHONDONTWRITEBYTECODE is
# set on CI, so a module left uncompiled is compiled again by every process that imports it
# (with none compiled the suite took 689 s instead of about 500), and pip compiles one file
# at a time (the install took 97 s, now 35 s + 36 s on 2 cores). Files that do not compile
# (test fixtures in other Python versions' syntax) are skipped, as pip skips them.
define COMPILE_SITE_PACKAGES
import compileall, sysconfig
compileall.compile_dir(sysconfig.get_path("purelib"), quiet=2, workers=0)
endef
export COMPILE_SITE_PACKAGES

.PHONY: setup test test-fast check-core reproduce bench constraints site paper clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -c constraints.txt -e ".[study,dev]"
	$(BIN)/python -c "$$COMPILE_SITE_PACKAGES"
	touch $(STAMP)

setup: $(STAMP)

# egocp's own modules are byte-compiled first: where PYTHONDONTWRITEBYTECODE is set (as on CI),
# every process that imports them (each notebook kernel, each subprocess) would compile them again.
test: $(STAMP)
	$(BIN)/python -m compileall -q egocp
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m compileall -q egocp
	$(BIN)/python -m pytest -m "not slow"

check-core:
	bash .ci/core_only $(PYTHON)

reproduce: $(STAMP)
	$(BIN)/python -m compileall -q egocp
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
