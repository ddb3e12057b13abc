# skyscout: the two commands of the README are `make demo` and `make test`.
PYTHON ?= python3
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
