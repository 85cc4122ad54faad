# diskpile: the two set-up commands are `make reproduce` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

DOCS_STAMP := $(VENV)/.docs-installed

.PHONY: docs test coverage lint typecheck bench bench-peers reproduce reproduce-ensemble study-convergence study-friction \
	study-precision study-unload clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pip install -q ovito || echo "ovito did not install here: its export test skips"
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# the unit tier (pytest -m unit; tiers: tests/conftest.py) without numba's JIT, so that
# coverage sees the kernels of diskpile/native; the report also in build/coverage/
coverage: $(STAMP)
	NUMBA_DISABLE_JIT=1 $(BIN)/python -m pytest -q -m unit --cov=diskpile --cov-report=term \
		--cov-report=html:build/coverage

# pyflakes, syntax and line length (pyproject.toml [tool.ruff])
lint: $(STAMP)
	$(BIN)/ruff check src tests studies benchmarks docs/tutorials

# the type check of src/diskpile (pyproject.toml [tool.mypy])
typecheck: $(STAMP)
	$(BIN)/mypy

# the documentation site into build/site (warnings are errors; the tutorials execute)
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install -q -e '.[test,docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

bench: $(STAMP)
	$(BIN)/python benchmarks/engine.py --write BENCHMARKS.md

# diskpile against LAMMPS and YADE on the same pile (YADE: apt-get install yade)
bench-peers: $(STAMP)
	$(BIN)/python benchmarks/peers/run.py --write BENCHMARKS.md

reproduce: $(STAMP)
	$(BIN)/diskpile run configs/paper.toml --out results/paper
	$(BIN)/diskpile report results/paper/run.h5 --out results/paper
	@echo "report: results/paper/report.html (and report.md, results.json, figures/, slices.csv)"

reproduce-ensemble: $(STAMP)
	$(BIN)/diskpile reproduce configs/paper.toml --seeds 8 --dt 3.16e-6 --jobs 2 --out results/ensemble

# the elastic constants against pile width (25-200 D_max) and ensemble size, into
# results/convergence/ and docs/convergence.md (finished piles are reused)
study-convergence: $(STAMP)
	$(BIN)/python studies/convergence.py

# the estimators on synthetic increments and the jackknife errors against the scatter of the
# 25 D_max ensemble of study-convergence, into results/precision/ and docs/precision_tables.md
study-precision: $(STAMP)
	$(BIN)/python studies/precision.py

# unloading cycles of the 8-pile ensemble (steps and ramps) and of the 64 piles of
# study-convergence's first width, with the incremental path and the onset's prediction,
# into results/unload_study.json and docs/figures/unload_*.png (finished runs are reused)
study-unload: $(STAMP)
	$(BIN)/python studies/unload.py

# the theory ladder across friction (mu 0.05-0.8) and kt/kn (0.2-1), 8 piles a point on 2
# workers (diskpile sweep), into results/friction/ and docs/friction_tables.md (reused piles)
study-friction: $(STAMP)
	$(BIN)/python studies/friction.py

clean:
	rm -rf results build *.egg-info
	find src -name '__pycache__' -prune -exec rm -rf {} +
