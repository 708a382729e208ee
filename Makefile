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

.PHONY: venv compile demo test lint docs reference bench figures architecture bag-identity clean

venv: $(STAMP)

# hydrobench is installed editable in setuptools' compat mode: a .pth path entry, where the
# default mode's import hook costs every `hydrobench` command tens of milliseconds at start.
# One progress line per step; the commands' own output (pip's) goes to $(LOG), whose tail
# and path are printed when a step fails. $(call step,WHAT,COMMAND): COMMAND without commas.
LOG := $(VENV)/install.log
step = start=$$(date +%s); printf '%s ... ' "$(1)"; \
	if ( $(2) ) >>$(LOG) 2>&1; then echo "ok ($$(( $$(date +%s) - start )) s)"; \
	else echo FAILED; echo "--- last lines of $(LOG):"; tail -n 25 $(LOG); \
	echo "--- the full log is $(LOG)"; exit 1; fi

$(STAMP): requirements.txt requirements-dev.txt setup.py
	@mkdir -p $(VENV) && : > $(LOG)
	@$(call step,creating the virtualenv in $(VENV),$(PYTHON) -m venv $(VENV))
	@$(call step,installing dependencies (requirements-dev.txt; a few minutes the first time),\
		$(BIN)/python -m pip install --upgrade pip && \
		$(BIN)/python -m pip install -r requirements-dev.txt)
	@$(call step,installing hydrobench (editable),\
		$(BIN)/python -m pip install -e . --config-settings editable_mode=compat)
	@touch $@

# The solver compiled ahead of time (hydrobench compile): once per source version, so that
# every later run starts without numba; a machine without a C compiler runs without it.
# The package's bytecode too: where PYTHONDONTWRITEBYTECODE is set, every process (the
# tests start hundreds) would otherwise compile the modules it imports, some 0.1 s each.
compile: $(STAMP)
	@$(BIN)/python -m compileall -q hydrobench
	@printf 'compiling the solver ahead of time (hydrobench compile; about 40 s once per source version) ... '
	@$(BIN)/hydrobench compile || echo "not built: runs compile the model with numba at start-up instead"

demo: compile
	@echo "running open_loop_step (config/scenarios/open_loop_step.yaml; the first run compiles the model, about a minute) ..."
	@$(BIN)/hydrobench simulate config/scenarios/open_loop_step.yaml \
		-o bags/open_loop_step --plot bags/open_loop_step.png --overwrite

test: compile
	@echo "running the tests (pytest -q test) ..."
	@ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) \
		$(BIN)/python -m pytest -q test

lint: $(STAMP)
	$(BIN)/ruff check .

# The documentation site (mkdocs.yml) into site/: the generated reference pages first (the CLI
# from its parsers, the configuration keys from the schema), then mkdocs with --strict.
docs: reference
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# docs/reference/cli.md and config.md written again from the code (test/test_docs.py checks
# that the committed pages are current).
reference: $(STAMP)
	$(BIN)/python tools/reference.py

figures: $(STAMP)
	$(BIN)/hydrobench valve-figures -o docs/figures --overwrite

# The dependency graph in docs/architecture.md, drawn from the code.
architecture: $(STAMP)
	$(BIN)/python tools/dependency_graph.py --write

# open_loop_step's bag from BASE (a commit) and from the work tree: the same bytes?
BASE ?= HEAD
bag-identity: $(STAMP)
	$(BIN)/python tools/bag_identity.py $(BASE)

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build install log site *.egg-info .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
