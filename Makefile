# ledcomm — two commands on a fresh machine: `make run` and `make test`.
# Both create .venv when missing and install the `all` and `dev` extras with the pinned
# constraints (torch and torchvision come from this platform's local wheels).

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export OMP_NUM_THREADS ?= 2
export YOLO_OFFLINE := true
export YOLO_AUTOINSTALL := false
export YOLO_CONFIG_DIR := $(CURDIR)/.yolo
export MPLBACKEND := Agg

.PHONY: run test lint install weights bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/pip install -q torch==2.14.1 torchvision==0.29.1
	$(BIN)/pip install -q -c constraints.txt -e ".[all,dev]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/ledcomm encode --signal call_for_help --state a=0.5,n=1,t=0.5,c=1,d=0.5,f=0.5
	$(BIN)/ledcomm decode $$($(BIN)/ledcomm encode --signal call_for_help --state a=0.5,n=1,t=0.5,c=1,d=0.5,f=0.5 | head -n 1)

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	$(BIN)/pytest

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
