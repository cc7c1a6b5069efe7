# Tasks; each uses the project's virtual environment (make setup first).
PY := .venv/bin/python

.PHONY: setup lint types test wheel validate report mutants
setup:
	python3 -m venv .venv && .venv/bin/pip install -e '.[test]'
lint:
	.venv/bin/ruff check .
types:
	bash .ci/types
test: lint types
	$(PY) -m pytest -q
wheel:
	$(PY) -m pip wheel --no-deps -w dist .
validate:
	.venv/bin/grainheat validate
report:
	.venv/bin/grainheat validate --out docs
mutants:
	cd benchmarks && ../$(PY) mutants.py --write
