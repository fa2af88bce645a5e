# halfpipe -- the README's commands. Everything installs itself into .venv.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# One .venv, and a stamp per install of this pyproject.toml: the package alone (all the
# demo needs) and the package with its [test] extra (the test tools), built on the first.
KEY    := $(shell cat pyproject.toml | cksum | cut -d' ' -f1)
BASE_STAMP := $(VENV)/.installed-$(KEY)
STAMP  := $(VENV)/.installed-$(KEY)-test
OUT    := out
# Test processes (pytest-xdist): one per CPU this process may use, at most 4 (each holds
# SymPy and the model; the longest tests bound what more would win). `make test JOBS=0`
# runs the suite in one process. A test file runs in one process (--dist loadfile): its
# module fixtures (optimisations, a wheel) are computed once, not once per process.
JOBS   ?= $(shell $(BIN)/python -c "import os; print(min(4, len(os.sched_getaffinity(0)) \
	if hasattr(os, 'sched_getaffinity') else os.cpu_count() or 1))")

.PHONY: all install test demo generated check-generated native bench paper lint mutants clean

all: test

$(BASE_STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e .
	@for stamp in $(VENV)/.installed-*; do \
		case "$$stamp" in $(BASE_STAMP)|$(STAMP)) ;; *) rm -f "$$stamp" ;; esac; done
	@touch $@

$(STAMP): $(BASE_STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $@

install: $(STAMP)

## native: build (or find in the cache) the compiled model
native: $(BASE_STAMP)
	$(BIN)/halfpipe derive --quiet

## test: set up, build, and run the whole test suite, on JOBS processes
test: $(STAMP) native
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile

## demo: the main job on the built-in default scenario, outputs into out/
demo: $(BASE_STAMP)
	@mkdir -p $(OUT)
	$(BIN)/halfpipe derive --json $(OUT)/derive.json
	$(BIN)/halfpipe simulate --model both --json $(OUT)/simulate.json \
		--csv $(OUT)/simulate.csv --plot $(OUT)/simulate.png
	$(BIN)/halfpipe optimise --json $(OUT)/optimise.json --csv $(OUT)/optimise.csv \
		--plot $(OUT)/optimise.png

## generated: re-derive the emitted C in generated/
generated: $(BASE_STAMP)
	$(BIN)/python -m codegen --out generated

check-generated: $(BASE_STAMP)
	$(BIN)/python -m codegen --out generated --check

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,bench]'
	$(BIN)/python bench/run.py

## paper: regenerate docs/reproduction.md (the paper's results beside ours) and its figure
paper: $(BASE_STAMP) native
	$(BIN)/python -m halfpipe_cli.report.reproduction --out docs/reproduction.md --figures docs/figures

lint: $(STAMP)
	$(BIN)/ruff check .

## mutants: put known bugs into a temporary copy one at a time; fail if a test misses one
mutants: $(STAMP) native
	$(BIN)/python tools/mutants.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info .pytest_cache .ruff_cache
