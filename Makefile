SHELL=/bin/bash
LINT_PATHS=sb3_jsrl/ tests/ examples/ benchmarks/

test:
	python -m pytest tests -n 2 --dist loadgroup

type:
	mypy sb3_jsrl

lint:
	ruff check ${LINT_PATHS}
	black --check ${LINT_PATHS}

format:
	ruff check --fix --select I ${LINT_PATHS}
	black ${LINT_PATHS}

# Warnings are errors; intersphinx inventories are fetched only with SB3_JSRL_INTERSPHINX=1 (see docs/conf.py).
docs:
	sphinx-build -W --keep-going -b html docs docs/_build/html

# Every table and quoted figure of docs/reproduction.md (and README's headline) from the committed results.
reproduction-tables:
	python benchmarks/reproduction_tables.py

check: lint type test

.PHONY: test type lint format docs check reproduction-tables
