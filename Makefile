# make demo  : create .venv if missing, install hylos (and compile its kernels into the user's
#              cache: hylos warmup), run the main job (hylos reproduce)
# make test  : same set-up, then lint (ruff), the docs site (--strict) and the test suite
#              (tests marked slow left out: pytest -m slow runs them)
# make docs  : the documentation site into site/ (mkdocs --strict, tutorials executed)
# make bench : benchmarks, quick versions (a few minutes; not part of the tests);
#              make bench-full: the long versions
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

export MPLBACKEND := Agg
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test lint format bench bench-full clean venv docs docs-check

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,docs]"
	$(BIN)/hylos warmup || echo "hylos warmup failed: the kernels will compile on first use"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/hylos reproduce --out $(OUT)/reproduce

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks examples
	$(BIN)/ruff check --fix src tests benchmarks examples

test: lint docs-check
	$(BIN)/python -m pytest -q -m "not slow"

docs: $(STAMP)
	$(BIN)/mkdocs build --strict --site-dir site

# the site with warnings as errors, tutorials not executed again (the tests ran them)
docs-check: $(STAMP)
	HYLOS_DOCS_EXECUTE=false NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet \
	  --site-dir $(OUT)/site-check

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py --out $(OUT)/bench

bench-full: $(STAMP)
	$(BIN)/python benchmarks/run_all.py --full --out $(OUT)/bench

clean:
	rm -rf $(VENV) $(OUT) build site .cache src/*.egg-info .pytest_cache .ruff_cache
