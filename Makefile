# The scooter book and package.  `make book` builds the site, `make test` runs the tests.
# Both create the virtual environment .venv from environment.txt when it is missing.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test book lab bench bench-peers exercises grade clean-cache clean

$(STAMP): environment.txt pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r environment.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@touch $@

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest tests scooter --doctest-modules

book: $(STAMP)
	$(VENV)/bin/jupyter-book build --all -W --keep-going --builder html .

lab: $(STAMP)
	$(VENV)/bin/jupyter lab $(if $(filter 0,$(shell id -u)),--allow-root) \
		--ServerApp.contents_manager_class=jupytext.TextFileContentsManager book

bench: $(STAMP)
	$(PY) -m scooter bench

# Same-work race against PyDy (book chapter 10, last section): needs the optional extra
# `pip install .[peers]` (PyDy, Cython and a C compiler); writes book/data/bench_peers.json.
bench-peers: $(STAMP)
	@$(PY) -c "import pydy, Cython" 2>/dev/null || $(PY) -m pip install -q "pydy==0.9.4" "cython==3.3.2"
	$(PY) -m scooter.bench_peers --json book/data/bench_peers.json

# Course exercises (exercises/README.md): `make exercises` regenerates the student release from
# exercises/solutions; `make grade` grades exercises/ (TARGET=solutions or TARGET=DIR to grade
# another folder, GRADE_ARGS for more pytest options) and ends with the score table and
# results.json. It exits 0 whatever the score (pytest's "tests failed" status 1 is the score, not
# an error); `pytest exercises` keeps pytest's exit status.
exercises: $(STAMP)
	$(PY) exercises/release.py

grade: $(STAMP)
	@$(PY) -m pytest exercises -q --tb=no -rN $(if $(TARGET),--target=$(TARGET)) $(GRADE_ARGS); \
	status=$$?; if [ $$status -eq 1 ]; then status=0; fi; exit $$status

clean-cache: $(STAMP)
	$(PY) -m scooter cache clear

clean:
	rm -rf _build
