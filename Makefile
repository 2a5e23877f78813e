# Two entry points (see README): `make demo` runs the shipped examples, `make test` runs the suite.
# Both create or update the virtual environment in .venv from pyproject.toml.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

# the test suite runs on this many cores (pytest-xdist); file order within each worker
TEST_WORKERS ?= 2

.PHONY: demo test bench fuzz audit clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/flexmotion gantry design examples/gantry_chip_mounter.toml --out out/gantry_chip_mounter
	$(BIN)/flexmotion gantry simulate examples/gantry_chip_mounter.toml --out out/gantry_chip_mounter/simulate
	$(BIN)/flexmotion gantry sweep examples/gantry_chip_mounter.toml --beta 0.1:10:20 --out out/gantry_chip_mounter/sweep --quiet
	$(BIN)/flexmotion gantry montecarlo examples/gantry_chip_mounter_tolerances.toml --samples 200 --out out/gantry_chip_mounter/montecarlo --quiet
	mkdir -p out/arm_paper
	$(BIN)/flexmotion arm rigid-torques examples/arm_paper.toml --out out/arm_paper/torques.csv
	$(BIN)/flexmotion arm simulate examples/arm_paper.toml --torques out/arm_paper/torques.csv --out out/arm_paper
	$(BIN)/flexmotion arm solve examples/arm_paper.toml --out out/arm_paper/solve
	$(BIN)/flexmotion arm solve examples/arm_precise.toml --out out/arm_precise/solve
	$(BIN)/flexmotion arm solve examples/arm_vertical.toml --out out/arm_vertical/solve
	$(BIN)/flexmotion arm solve examples/arm_three_link.toml --out out/arm_three_link/solve

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -n $(TEST_WORKERS) -p no:randomly

# a long randomised property-based campaign over generated configs, counts by outcome (tests/README.md)
FUZZ_EXAMPLES ?= 300
FUZZ_SEED ?= 1
fuzz: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python benchmarks/fuzz.py --examples $(FUZZ_EXAMPLES) --seed $(FUZZ_SEED) --save out/fuzz

# the whole suite under several OpenBLAS kernels, 1 and 2 BLAS threads and random orders (tests/README.md)
audit: $(STAMP)
	$(BIN)/python tools/audit_suite.py

bench: $(STAMP)
	$(BIN)/python benchmarks/gantry.py
	$(BIN)/python benchmarks/gantry_dynamics.py
	$(BIN)/python benchmarks/arm_ocp.py

clean:
	rm -rf $(VENV) out build src/*.egg-info
