# Two commands on a fresh machine: `make demo` and `make test` (both create .venv when missing).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: install demo test bench clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/pcc-pin demo

test: install
	$(VENV)/bin/ruff check pcc_pin tests scripts examples
	$(PY) -m pytest -q

bench: install
	$(PY) scripts/bench_dynamics.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache demo-out
