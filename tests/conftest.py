"""Test-session settings: single-threaded BLAS (see flexmotion/cli.py: the problems are small
and threads only contend for the two cores), a non-interactive matplotlib backend."""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")
