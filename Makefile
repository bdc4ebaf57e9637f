# Corner Tiles: `make demo` and `make test` set up .venv themselves on first use.
PY_BOOT ?= python3.11
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed-$(shell cat requirements.txt requirements-extras.txt | sha1sum | cut -c1-12)

.PHONY: test test-core lint test-blender-matrix demo bench extension clean venv

venv: $(STAMP)

$(STAMP): requirements.txt requirements-extras.txt
	@command -v $(PY_BOOT) >/dev/null 2>&1 || { echo "error: $(PY_BOOT) not found (bpy 5.0.1 needs Python 3.11)"; exit 1; }
	@[ -x $(PY) ] || $(PY_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet -r requirements-extras.txt
	@rm -f $(VENV)/.installed-*
	@touch $@

test: $(STAMP)
	$(PY) -m pytest -q tests

# the Blender tests on every supported Blender (4.2 LTS, 4.5 LTS, 5.0), one cached venv each in
# .venv-blender/, then the files the older ones saved opened by the newest (tools/blender_matrix.py);
# MATRIX_ARGS=--skip-main-tests when `make test` already ran them on the main pin
test-blender-matrix: $(STAMP)
	$(PY) tools/blender_matrix.py --boot $(PY_BOOT) $(MATRIX_ARGS)

test-core: $(STAMP)
	$(PY) -m pytest -q tests -m "not blender"

# pycodestyle + pyflakes checks (ruff, configured in pyproject.toml)
lint: $(STAMP)
	$(PY) -m ruff check .

demo: $(STAMP)
	$(PY) -m examples.demo

bench: $(STAMP)
	$(PY) bench/tiling.py

extension: $(STAMP)
	$(PY) tools/build_extension.py $(if $(PLATFORM),--platform $(PLATFORM))

clean:
	rm -rf out dist .pytest_cache .venv-blender
