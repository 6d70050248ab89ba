# make demo: set up (if needed) and run the bundled example end to end.
# make test: set up (if needed) and run the whole test suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= demo-output

# The SITL tier of `make test` runs against a real ArduSub SITL when ARDUSUB_SITL names one: the
# binary beside the repo (../shared/sitl/ardusub) unless the user names their own (set it empty to
# skip the tier). ARDUSUB_SITL_DEFAULTS is its parameter file, likewise.
SHARED_SITL := $(abspath ../shared/sitl)
ifeq ($(origin ARDUSUB_SITL),undefined)
ifneq ($(wildcard $(SHARED_SITL)/ardusub),)
export ARDUSUB_SITL := $(SHARED_SITL)/ardusub
endif
endif
ifeq ($(origin ARDUSUB_SITL_DEFAULTS),undefined)
ifneq ($(wildcard $(SHARED_SITL)/sub.parm),)
export ARDUSUB_SITL_DEFAULTS := $(SHARED_SITL)/sub.parm
endif
endif

.PHONY: demo test test-sitl bench clean venv browser

venv: $(STAMP)

NATIVE := $(wildcard gbnn_mission/native/*.c gbnn_mission/native/*.h) gbnn_mission/native/digest.py

# pip builds the C kernels (setup.py) too; a changed C source rebuilds them
$(STAMP): pyproject.toml setup.py $(NATIVE)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@echo "compiling the fast planner's kernels once (numba caches them)"
	$(PY) -m gbnn_mission.cli plan-grid gbnn_mission/examples/pocket-12.map --quiet --engine numba > /dev/null
	$(PY) -m gbnn_mission.cli plan-grid gbnn_mission/examples/pocket-12.map --quiet --sweep lanes --engine numba > /dev/null
	@echo "byte-compiling the package and the tests' rewritten asserts once (each test worker would)"
	$(PY) -m compileall -q gbnn_mission sitl > /dev/null
	$(PY) -m pytest -q --collect-only -p no:cacheprovider > /dev/null
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m gbnn_mission.demo --out $(OUT)

# browser: Debian's chromium for the browser tests (tests/report, tests/service/test_live_page.py,
# driven by Playwright from the dev extra; Playwright's own browser download is never used).
# Installed only as root with apt-get and no /usr/bin/chromium; otherwise says why they skip.
APT_CHROMIUM := DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium
browser:
	@if [ -x /usr/bin/chromium ]; then echo "browser tests: /usr/bin/chromium"; \
	elif [ "$$(id -u)" != 0 ]; then echo "browser tests will skip: /usr/bin/chromium is missing (as root: apt-get install chromium)"; \
	elif ! command -v apt-get > /dev/null; then echo "browser tests will skip: /usr/bin/chromium is missing and there is no apt-get"; \
	else echo "installing Debian's chromium for the browser tests (apt-get)"; \
	  $(APT_CHROMIUM) > /dev/null 2>&1 || { apt-get update -qq > /dev/null 2>&1 && $(APT_CHROMIUM) > /dev/null 2>&1; } \
	  || echo "browser tests will skip: apt-get install chromium failed"; fi

test: $(STAMP) browser
	@echo "ArduSub SITL tier: $${ARDUSUB_SITL:-skipped (ARDUSUB_SITL is not set)}"
	$(PY) -m pytest -q -n 4 --dist loadscope --no-loadscope-reorder -m "not sitl"
	$(PY) -m pytest -q -m sitl

test-sitl: $(STAMP)
	$(PY) -m pytest -q -m sitl tests/sitl

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .hypothesis
