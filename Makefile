# Developer entry points. `make demo` and `make test` need only python3 and make: the
# virtualenv in .venv is built on first use and rebuilt when the requirements change.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.stamp

# Each run picks its own DDS domain from its process id unless ROS_DOMAIN_ID is set, so
# concurrent runs on one machine do not see each other's nodes. Kept in 20..99: the ROS 2
# docs warn that domain IDs above 101 can collide with Linux's ephemeral ports.
ifeq ($(origin ROS_DOMAIN_ID),undefined)
ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 80 + 20 )))
endif

.PHONY: venv demo test lint bench figures clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dev.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -r requirements-dev.txt
	$(BIN)/python -m pip install -e .
	touch $@

demo: $(STAMP)
	$(BIN)/hydrobench simulate config/scenarios/open_loop_step.yaml \
		-o bags/open_loop_step --plot bags/open_loop_step.png --overwrite

test: $(STAMP)
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) \
		$(BIN)/python -m pytest -q test

lint: $(STAMP)
	$(BIN)/ruff check .

figures: $(STAMP)
	$(BIN)/hydrobench valve-figures -o docs/figures

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
