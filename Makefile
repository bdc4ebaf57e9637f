# Corner Tiles: `make demo` and `make test` set up .venv themselves on first use.
PY_BOOT ?= python3.11
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed-$(shell sha1sum requirements.txt | cut -c1-12)

.PHONY: test test-core demo bench extension clean venv

venv: $(STAMP)

$(STAMP): requirements.txt
	@command -v $(PY_BOOT) >/dev/null 2>&1 || { echo "error: $(PY_BOOT) not found (bpy 5.0.1 needs Python 3.11)"; exit 1; }
	@[ -x $(PY) ] || $(PY_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	@rm -f $(VENV)/.installed-*
	@touch $@

test: $(STAMP)
	$(PY) -m pytest -q tests

test-core: $(STAMP)
	$(PY) -m pytest -q tests -m "not blender"

demo: $(STAMP)
	$(PY) -m examples.demo

bench: $(STAMP)
	$(PY) bench/tiling.py

extension: $(STAMP)
	$(PY) tools/build_extension.py $(if $(PLATFORM),--platform $(PLATFORM))

clean:
	rm -rf out dist .pytest_cache
