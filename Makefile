# `make demo` and `make test` set everything up on a fresh clone (C compiler,
# Rust and Python 3.11 present): a virtualenv with the pinned dependencies,
# then the native module built in release mode.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEPS := $(VENV)/.deps-installed
NATIVE := $(VENV)/.native-built
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml pyproject.toml

.PHONY: demo test test-rust test-python check build clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(DEPS): requirements.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	touch $@

$(NATIVE): $(DEPS) $(RUST_SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin develop --release --quiet
	touch $@

build: $(NATIVE)

demo: build
	$(BIN)/softgrain run examples/single_grain/demo.toml -o demo-out --overwrite
	$(BIN)/softgrain plot demo-out
	$(BIN)/softgrain run examples/compaction/small.toml -o demo-out/compaction --overwrite
	$(BIN)/softgrain analyse demo-out/compaction
	$(BIN)/softgrain plot demo-out/compaction
	@echo "Single grain: open demo-out/points.pvd in ParaView; figures demo-out/fig7_force_displacement.png, demo-out/fig9_stress_strain.png"
	@echo "Compaction of 30 grains: open demo-out/compaction/points.pvd; figures demo-out/compaction/fig10_snapshots.png ... fig15_jacobian.png"

# In release mode and over the whole workspace, so that cargo resolves the
# same dependency features as maturin's build and reuses its optimised faer and
# nalgebra instead of compiling them a second time (minutes on two cores).
test-rust: build
	PYO3_PYTHON=$(abspath $(BIN)/python) cargo test --release --workspace --quiet

# Two workers (pytest-xdist), each file's tests on one of them so that a file's shared
# runs are computed once; then, alone, the tests marked whole_machine (MPI ranks and
# thread counts, which need both cores: a rank waiting at a collective spins on the
# core the other rank needs). On the project's two cores while another job compiled:
# 112 + 61 s instead of 248 s in one pool (an MPI test 51 s instead of 9 s); on the
# same cores idle, 70 + 42 s against 107 s: a little slower, and no MPI run near its
# 120 s timeout when the machine is shared. Both phases run even when the first fails,
# so that a failing run reports every test.
test-python: build
	status=0; \
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not whole_machine" || status=1; \
	$(BIN)/python -m pytest -q -p no:xdist -m whole_machine || status=1; \
	exit $$status

test: test-rust test-python

# The one-minute loop for development: the core's unit tests and the Python unit tests.
check: build
	PYO3_PYTHON=$(abspath $(BIN)/python) cargo test --release --workspace --quiet --lib
	$(BIN)/python -m pytest -q tests/unit

clean:
	rm -rf $(VENV) target demo-out
