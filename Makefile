# The two commands: `make run` and `make test`. Both create .venv/ on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RUN_STAMP := $(VENV)/.installed-run
TEST_STAMP := $(VENV)/.installed-test
# The service's tests run in a venv of their own that holds no trainer dependency (no torch,
# gymnasium or highway-env): proof that the service runs without the simulator.
SERVICE_VENV := .venv-service
SERVICE_BIN := $(SERVICE_VENV)/bin
SERVICE_STAMP := $(SERVICE_VENV)/.installed
FIXTURES := runs/test-fixtures
RUN_DIR ?= runs/quickstart

CHROMIUM := /usr/bin/chromium
# The tests run in this many processes (pytest-xdist), one per core of the 2-core machine they
# are sized for; TEST_WORKERS=0 runs them in one. The service's tests marked `serial` (they time
# answers or measure CPU) run after the rest, one after another, with the cores to themselves.
TEST_WORKERS ?= 2
SERVICE_TESTS := SERVICE_ONLY=1 DILEMMA_TEST_FIXTURES=$(CURDIR)/$(FIXTURES) \
  $(SERVICE_BIN)/python -m pytest tests/backend

.PHONY: run train test bench screenshots clean

$(RUN_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[trainer,service]'
	touch $@

$(TEST_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(RUN_STAMP)

$(SERVICE_STAMP): pyproject.toml
	test -x $(SERVICE_BIN)/python || $(PYTHON) -m venv $(SERVICE_VENV)
	$(SERVICE_BIN)/python -m pip install --quiet --upgrade pip
	$(SERVICE_BIN)/python -m pip install --quiet -e '.[service,service-test]'
	touch $@

run: $(RUN_STAMP)
	$(BIN)/trainer defaults --out runs/default
	$(BIN)/trainer publish --out runs/publication
	$(BIN)/backend import runs/publication runs/default/*/*-seed0
	$(BIN)/backend serve

train: $(RUN_STAMP)
	$(BIN)/trainer quickstart --out $(RUN_DIR)

# The browser tests drive Debian's Chromium (never a downloaded browser); install it once.
# Where it cannot install (not root, no apt), it stops at once with the one command that does.
$(CHROMIUM):
	@(DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
	  { echo "make test needs Chromium for the browser tests: sudo apt-get install -y chromium" >&2; \
	    exit 1; }

test: $(TEST_STAMP) $(SERVICE_STAMP) $(CHROMIUM)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	rm -rf $(FIXTURES)
	$(BIN)/python -m tests.backend.trained_fixtures $(FIXTURES)
	$(BIN)/python -m pytest --ignore=tests/backend -n $(TEST_WORKERS)
	$(SERVICE_TESTS) -n $(TEST_WORKERS) -m "not serial"
	$(SERVICE_TESTS) -m serial

# What a reviewer looks at: a scene, a replay at impact and the results page, desktop and phone,
# en and zh, written to screenshots/ (index.md lists them).
screenshots: $(TEST_STAMP) $(SERVICE_STAMP) $(CHROMIUM)
	rm -rf screenshots $(FIXTURES)
	$(BIN)/python -m tests.backend.trained_fixtures $(FIXTURES)
	SERVICE_ONLY=1 DILEMMA_TEST_FIXTURES=$(CURDIR)/$(FIXTURES) SCREENSHOTS_DIR=$(CURDIR)/screenshots \
	  $(SERVICE_BIN)/python -m pytest -q tests/backend/screenshots.py

# Every bench, ours against its reference in one run; the results file the README links.
bench: $(TEST_STAMP)
	$(BIN)/python tests/bench/run_all.py --out docs/bench-results.md $(NAMES)

clean:
	rm -rf $(VENV) $(SERVICE_VENV) runs screenshots .pytest_cache .ruff_cache
