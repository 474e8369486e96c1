# Two commands do all set-up on a fresh machine: `make run` and `make test` (see README.md).
SHELL := /bin/bash
VENV ?= $(CURDIR)/.venv
ENV := source tools/env.sh &&
PARAMS ?= config/default.yaml

.PHONY: venv run test test-fast lint docs bench figures

venv:
	@VENV=$(VENV) tools/bootstrap.sh

run: venv
	@$(ENV) mkdir -p bags && exec sim_node --ros-args --params-file $(PARAMS) -p record:=true

lint: venv
	@$(ENV) ruff check friction_osc_ros tests benchmarks launch setup.py
	@$(ENV) mypy --config-file mypy.ini

test: venv lint
	@$(ENV) python -m pytest -q tests

docs: venv
	@$(ENV) sphinx-build -E -W --keep-going -q -b html docs docs/_build/html

bench: venv
	@$(ENV) python benchmarks/run_all.py

figures: venv
	@$(ENV) friction_osc_figures --out docs/figures

test-fast: venv
	@$(ENV) python -m pytest -q -m 'not ros and not slow and not browser' tests
