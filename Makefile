# gyrocal: two commands on a fresh machine: `make demo` and `make test`.
# uv is pinned and installed from PyPI into .tools/; .venv is built on the machine's python3
# from uv.lock (uv never downloads an interpreter here).
PYTHON ?= python3
UV_VERSION := 0.13.8
UV := .tools/bin/uv
VENV := .venv
PY := $(VENV)/bin/python
export UV_PYTHON_DOWNLOADS := never

.PHONY: install demo test bench firmware clean

$(UV):
	$(PYTHON) -m venv .tools
	.tools/bin/pip install --quiet --disable-pip-version-check uv==$(UV_VERSION)

# the estimator's C core (estimator/_c) is compiled by the build hook when uv installs the project
$(VENV)/.installed: uv.lock pyproject.toml hatch_build.py $(wildcard estimator/_c/*.c estimator/_c/*.h) | $(UV)
	$(UV) sync --frozen --python $(PYTHON) --all-extras
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/gyrocal demo $(DEMO_ARGS)

test: install
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: install
	$(PY) -m benchmarks --write-readme $(BENCH_ARGS)

firmware:
	$(MAKE) -C firmware_bridge/c cross

clean:
	rm -rf $(VENV) .tools .pytest_cache
