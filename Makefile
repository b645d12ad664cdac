# tsnvae-lite: every command a student, lecturer or CI needs. `make help` lists them.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
KERNEL := tsnvae-lite
# Notebooks run in parallel on both cores; each may take minutes in test mode. Tests of one xdist group
# (the reproduce and study pipelines) share a worker, so they share one fast Table I.
PYTEST_ARGS ?= -n 2 --dist loadgroup --nbmake-timeout=900

.DEFAULT_GOAL := help
.PHONY: help lab lab-lecturer test doctor notebooks bench reproduce study lessons hub

help: ## list the commands
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F ':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

# The environment is rebuilt only when environment.txt or pyproject.toml change.
$(STAMP): environment.txt pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m ipykernel install --sys-prefix --name $(KERNEL) --display-name "Python (tsnvae-lite)" >/dev/null
	@touch $(STAMP)

lab: $(STAMP) ## open the kit in JupyterLab (127.0.0.1, with a token) at notebooks/00_start_here.ipynb
	$(PY) -m tsnvae_lite lab

lab-lecturer: $(STAMP) ## the same, with nbgrader's instructor tools (create assignment, formgrader)
	$(PY) -m tsnvae_lite lab --lecturer

# The student notebooks run where students get them: tests/test_release.py executes them inside a release.
# ruff (pyproject.toml's [tool.ruff]) fails the run on a lint finding before any test starts.
test: $(STAMP) ## lint, then run the unit tests and every notebook (solutions here, student ones in a release) in test mode
	$(PY) -m ruff check tsnvae_lite tests bench record
	TSNVAE_LITE_TEST=1 MPLBACKEND=Agg $(PY) -m pytest tests --nbmake solutions $(PYTEST_ARGS)

lessons: $(STAMP) ## for lecturers: train every run the lessons reuse, once, before a class (runs/lessons/)
	$(PY) -m tsnvae_lite lessons prepare

# JupyterHub (hub/requirements.txt) goes into the kit's environment, which also runs the students' servers;
# the proxy, configurable-http-proxy 5.3.0 (tsnvae_lite/classhub.py pins it), into .hub/ by npm.
hub: $(STAMP) ## for lecturers, as root: a class on this machine (JupyterHub on 127.0.0.1:8000, a server a student)
	$(PY) -m pip install --quiet -r hub/requirements.txt
	$(PY) -m tsnvae_lite hub

doctor: $(STAMP) ## check this machine: versions, headless rendering, torch
	$(PY) -m tsnvae_lite doctor

notebooks: $(STAMP) ## regenerate the student notebooks from solutions/
	$(PY) -m tsnvae_lite notebooks build

bench: $(STAMP) ## print the speed figures (name: value unit)
	$(PY) -m tsnvae_lite bench

reproduce: $(STAMP) ## the paper's Table I headless: collect, train nine methods, evaluate (results/, under 60 min)
	MPLBACKEND=Agg $(PY) -m tsnvae_lite reproduce --out results

study: $(STAMP) ## beyond the paper, after reproduce: error against training episodes, over 3 seeds and 3 data seeds (results/study/)
	MPLBACKEND=Agg $(PY) -m tsnvae_lite study --out results
