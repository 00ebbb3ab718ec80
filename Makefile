# Everything runs inside a local virtual environment made from pyproject.toml.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: setup demo test test-heavy quick lint bench clean docs blender

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

# Blender as a Python module, for the test that runs an exported .py script in Blender; its own environment,
# since the bpy wheel pins numpy < 2
BLENDER_VENV ?= .venv-blender
blender:
	test -x $(BLENDER_VENV)/bin/python || python3 -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install -q 'bpy>=4.2,<6'

demo: $(STAMP)
	$(VENV)/bin/brdffit demo --out out/demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -n 2 -q -m "not heavy" --durations=15

test-heavy: $(STAMP)
	$(PY) -m pytest -n 2 -q -m heavy --durations=15

docs: $(STAMP)
	$(PY) -m pip install -q -e '.[docs]'
	$(VENV)/bin/mkdocs build --strict --site-dir out/site
	$(PY) -m pytest -q -p no:cacheprovider tests/test_docs.py

quick: $(STAMP)
	$(PY) -m pytest -n 2 -q -m "not slow"

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(VENV)/bin/brdffit bench --json out/bench.json

clean:
	rm -rf $(VENV) $(BLENDER_VENV) out
