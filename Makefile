# skyscout: the two commands of the README are `make demo` and `make test`.
# The interpreter the venv is made from: the distribution's /usr/bin/python3 when it is 3.11 or newer
# and can make a venv, else the first python3 on PATH; `make PYTHON=...` picks another. Debian's and
# Ubuntu's builds are optimised (PGO, LTO); a default pyenv build is not, and ran a 6-agent stack with
# 8-9 % more CPU per sim second on this machine (docs/results.md, the thirtieth stop).
SYSTEM_PYTHON := $(shell /usr/bin/python3 -c 'import sys, venv, ensurepip; \
	sys.exit(sys.version_info < (3, 11))' 2>/dev/null && echo /usr/bin/python3)
PYTHON ?= $(or $(SYSTEM_PYTHON),python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint venv clean

venv: $(STAMP)

# MAVProxy is a test client only; its wheel asks for opencv-python, vtk and matplotlib,
# which would shadow our headless OpenCV, so it is installed without its optional GUI deps.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	$(BIN)/pip install --quiet --no-deps mavproxy
	$(BIN)/pip install --quiet --no-warn-conflicts pyserial pynmeagps defusedxml
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -q

demo: $(STAMP)
	$(BIN)/skyscout run companion/scenarios/valley.yaml --agents 2 --out runs/demo

clean:
	rm -rf $(VENV) runs .pytest_cache
