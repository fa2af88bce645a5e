# halfpipe -- the README's commands. Everything installs itself into .venv.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
OUT    := out

.PHONY: all install test demo generated check-generated native bench paper lint mutants clean

all: test

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@rm -f $(VENV)/.installed-*
	@touch $@

install: $(STAMP)

## native: build (or find in the cache) the compiled model
native: $(STAMP)
	$(BIN)/halfpipe derive --quiet

## test: set up, build, and run the whole test suite
test: $(STAMP) native
	$(BIN)/python -m pytest -q

## demo: the main job on the built-in default scenario, outputs into out/
demo: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/halfpipe derive --json $(OUT)/derive.json
	$(BIN)/halfpipe simulate --model both --json $(OUT)/simulate.json \
		--csv $(OUT)/simulate.csv --plot $(OUT)/simulate.png
	$(BIN)/halfpipe optimise --json $(OUT)/optimise.json --csv $(OUT)/optimise.csv \
		--plot $(OUT)/optimise.png

## generated: re-derive the emitted C in generated/
generated: $(STAMP)
	$(BIN)/python -m codegen --out generated

check-generated: $(STAMP)
	$(BIN)/python -m codegen --out generated --check

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,bench]'
	$(BIN)/python bench/run.py

## paper: regenerate docs/reproduction.md (the paper's results beside ours) and its figure
paper: $(STAMP) native
	$(BIN)/python -m halfpipe_cli.reproduction --out docs/reproduction.md --figures docs/figures

lint: $(STAMP)
	$(BIN)/ruff check .

## mutants: put known bugs into a temporary copy one at a time; fail if a test misses one
mutants: $(STAMP) native
	$(BIN)/python tools/mutants.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info .pytest_cache .ruff_cache
