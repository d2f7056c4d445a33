# quadpath developer targets. Everything runs in the project venv (.venv), created on first use.
VENV   := .venv
PYTHON := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
RUNTIME_STAMP := $(VENV)/.runtime

.PHONY: setup derive test lint run bench compare embedded embedded-bench fuzz clean

$(RUNTIME_STAMP): pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e .
	touch $(RUNTIME_STAMP)

$(STAMP): $(RUNTIME_STAMP)
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)   ## create .venv and install quadpath with its test tools (pinned versions)

derive: $(STAMP)  ## derive the normal form and regenerate generated/ (byte-reproducible)
	$(PYTHON) -m quadpath.derive.codegen --clean generated

test: $(STAMP)    ## the full test suite
	$(PYTHON) -m pytest -q

lint: $(STAMP)
	$(PYTHON) -m ruff check derive runtime tests bench embedded

run: $(RUNTIME_STAMP)  ## the main job: the default scenario (runtime dependencies only) -> out/default/
	$(VENV)/bin/quadpath simulate default

bench: $(STAMP)   ## the benchmark report: every figure with its command -> docs/benchmarks.md (~10 min)
	$(PYTHON) -m bench.report

compare: $(STAMP)  ## quadpath vs RotorPy SE3Control on RotorPy's Crazyflie -> docs/comparison.md (~8 min)
	$(PYTHON) -m bench.compare

embedded: $(STAMP)  ## cross-compile the float controller for Cortex-M4F, fly it under QEMU, check against the host
	$(MAKE) -C embedded check PYTHON=$(abspath $(PYTHON))

embedded-bench: $(STAMP)  ## host instructions per controller step (callgrind)
	$(MAKE) -C embedded callgrind PYTHON=$(abspath $(PYTHON))

fuzz: $(STAMP)  ## ASan+UBSan fuzz of the C controller, double and float
	$(MAKE) -C embedded fuzz PYTHON=$(abspath $(PYTHON))

clean:
	rm -rf out build .pytest_cache
	$(MAKE) -C embedded clean
