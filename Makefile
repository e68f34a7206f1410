# Two commands on a fresh machine: `make demo` and `make test` (both create .venv when missing).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: install demo test docs bench clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/pcc-pin demo

# the API reference (docs/, from the docstrings) into docs/_build/html; warnings are errors
docs: install
	$(PY) -m sphinx -b html -W --keep-going -q docs docs/_build/html

# the suite on every core (pytest-xdist; one test file per worker at a time, so a file's
# module fixtures are set up once), then alone the tests with wall-clock deadlines (servers,
# emulators, watchdogs, timers: a fully loaded machine would miss them, not the code)
test: install docs
	$(VENV)/bin/ruff check pcc_pin tests scripts examples
	$(PY) -m pytest -q -n auto --dist loadfile -m "not wallclock"
	$(PY) -m pytest -q -m wallclock

bench: install
	$(PY) scripts/bench_dynamics.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache demo-out docs/_build
