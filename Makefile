# make demo: set up (if needed) and run the bundled example end to end.
# make test: set up (if needed) and run the whole test suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= demo-output

.PHONY: demo test bench clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@echo "compiling the fast planner's kernels once (numba caches them)"
	$(PY) -m gbnn_mission.cli plan-grid gbnn_mission/examples/pocket-12.map --quiet > /dev/null
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m gbnn_mission.demo --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis
