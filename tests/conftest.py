"""Test-session settings: single-threaded BLAS (see flexmotion/cli.py: the problems are small
and threads only contend for the two cores), a non-interactive matplotlib backend. The
closing summary names the BLAS kernel and thread count the session ran under (tests/README.md:
no verdict may depend on them)."""

import os

from threadpoolctl import threadpool_limits

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# A plugin (pytest-randomly reseeds numpy) may have loaded numpy, and so its BLAS, before this
# file set the variable: limit the loaded BLAS too, to the count asked for (the audit sets 2).
threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")


def blas_description() -> str:
    """'openblas 0.3.31 SkylakeX, 1 thread' for each BLAS loaded by numpy and scipy."""
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (and scipy's)
    from threadpoolctl import threadpool_info
    seen = {f"{i['internal_api']} {i['version']} {i.get('architecture', '?')}, {i['num_threads']} "
            f"thread{'s' if i['num_threads'] > 1 else ''}" for i in threadpool_info() if i["user_api"] == "blas"}
    return "; ".join(sorted(seen)) or "no BLAS found"


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(f"BLAS: {blas_description()}")
