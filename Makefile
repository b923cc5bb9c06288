# spacebot: `make reproduce` and `make test` set up .venv by themselves.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MPLBACKEND := Agg
export PYTHONHASHSEED := 0

.PHONY: setup test test-fast test-long notebooks reproduce bench lint clean campaign

$(STAMP): requirements.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	touch $(STAMP)

setup: $(STAMP)

## Basilisk, test-only, in a virtualenv of its own (tests/requirements-basilisk.txt
## says why): the replay of an exported plan runs there.  Where it cannot be
## installed, make test goes on and tests/test_basilisk.py skips, saying so.
BSK_VENV := .venv-basilisk
BSK_STAMP := $(BSK_VENV)/.installed

$(BSK_STAMP): tests/requirements-basilisk.txt
	@test -x $(BSK_VENV)/bin/python || $(PYTHON) -m venv $(BSK_VENV)
	@if $(BSK_VENV)/bin/python -m pip install --quiet -r tests/requirements-basilisk.txt; \
	then touch $(BSK_STAMP); \
	else echo "warning: Basilisk did not install: tests/test_basilisk.py will skip"; fi

## Every test: the library's and, at the same time on the machine's second
## core, every notebook under nbval (its report printed after the library's;
## either failing fails the target).  The property tests run hypothesis's "ci"
## profile (fixed seed, small budget) and print how many examples they ran.
test: $(STAMP) $(BSK_STAMP)
	@status=0; nb=; \
	if ls notebooks/*.ipynb >/dev/null 2>&1; then \
	  $(PY) -m pytest -q -p no:cacheprovider --nbval-lax --nbval-current-env \
	    notebooks > .nbval.log 2>&1 & nb=$$!; \
	fi; \
	$(PY) -m pytest -q tests --hypothesis-show-statistics || status=1; \
	if [ -n "$$nb" ]; then \
	  wait $$nb || status=1; echo "--- notebooks (nbval) ---"; cat .nbval.log; \
	  rm -f .nbval.log; \
	fi; \
	exit $$status

test-fast: $(STAMP)
	$(PY) -m pytest -q -x tests

## The property tests with a long budget (random seed, 200 examples a test),
## then the seeded random-task campaign with 120 tasks (tests/test_campaign.py),
## 120 random reaction control systems (tests/test_thruster_campaign.py), every
## shipped task's Basilisk export (the move tasks too) and the
## path search on 30 random start/goal pairs (tests/test_search_campaign.py), then
## the slow variants CI leaves out (tests marked long).
test-long: $(STAMP)
	HYPOTHESIS_PROFILE=long $(PY) -m pytest -q -rxX tests/test_properties.py \
	  --hypothesis-show-statistics
	$(PY) -m pytest -q -rxX tests/test_campaign.py tests/test_thruster_campaign.py \
	  tests/test_check_campaign.py "tests/test_basilisk.py::test_every_shipped_task_exports" \
	  --campaign-tasks 120
	$(PY) -m pytest -q -rxX -s tests/test_search_campaign.py --search-pairs 30
	$(PY) -m pytest -q -rxX -m long tests --campaign-tasks 120

## The README's Monte Carlo table: 852 closed-loop runs of the reference task at
## margins 0, 0.1 and 0.2 on 2 workers (a few minutes a margin), in campaign/.
CAMPAIGN_RUNS ?= 852
campaign: $(STAMP)
	for margin in 0 0.1 0.2; do \
	  $(PY) -m spacebot montecarlo models/tasks/reference.yaml --runs $(CAMPAIGN_RUNS) \
	    --seed 2026 --margin $$margin --workers 2 --out campaign/margin-$$margin || exit 1; \
	done
	$(PY) -m spacebot.cli.montecarlo campaign/margin_trade campaign/margin-*/summary.json

## Re-execute the notebooks in place, so the committed ones show their results
## and figures on a code host (the inline backend, not the headless Agg that
## the tests use: with Agg a notebook keeps no image output).
notebooks: $(STAMP)
	MPLBACKEND=module://matplotlib_inline.backend_inline $(PY) -m jupyter nbconvert \
	  --to notebook --execute --inplace notebooks/*.ipynb

## The paper's example end to end, figures and summary in results/.
reproduce: $(STAMP)
	$(PY) -m spacebot reproduce --out results

## Speed against the peers (toppra, Drake's Toppra), one run: benchmarks/results/.
## The benchmark-only dependencies go into the same .venv, not requirements.txt.
BENCH_STAMP := $(VENV)/.bench-installed

$(BENCH_STAMP): $(STAMP) benchmarks/requirements.txt
	$(PY) -m pip install --quiet -r benchmarks/requirements.txt
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	$(PY) -m benchmarks.run --out benchmarks/results

lint: $(STAMP)
	$(PY) -m ruff check spacebot tests benchmarks

clean:
	rm -rf $(VENV) $(BSK_VENV) results .pytest_cache
