"""One BLAS thread for flexmotion's computations, whoever calls them.

The matrices here are small (hundreds of degrees of freedom): a threaded BLAS only contends for
the cores, and on a busy 2-core machine it made an eigensolve 40x slower and a whole gantry
design 3.5x slower from Python than from the command line (which sets the thread variables
before numpy loads). numpy is usually loaded long before flexmotion in a notebook, so the
library's entry points limit the BLAS at run time instead (threadpoolctl), for the duration of
the call, and restore the caller's setting after.

``FLEXMOTION_BLAS_THREADS`` (default 1) sets the limit; 0 leaves the BLAS as it is.
"""

from __future__ import annotations

import functools
import os

__all__ = ["blas_threads", "single_threaded_blas"]


def blas_threads() -> int | None:
    """The BLAS thread limit for flexmotion's calls: ``FLEXMOTION_BLAS_THREADS`` (default 1),
    None for 0 (no limit)."""
    raw = os.environ.get("FLEXMOTION_BLAS_THREADS", "1").strip()
    try:
        value = int(raw)
    except ValueError:
        from .errors import InputError
        raise InputError(f"FLEXMOTION_BLAS_THREADS: must be a whole number >= 0 (got {raw!r})") from None
    if value < 0:
        from .errors import InputError
        raise InputError(f"FLEXMOTION_BLAS_THREADS: must be a whole number >= 0 (got {raw!r})")
    return value or None


def single_threaded_blas(func):
    """Decorator: run ``func`` with the BLAS limited to :func:`blas_threads` threads."""
    @functools.wraps(func)
    def limited(*args, **kwargs):
        limit = blas_threads()
        if limit is None:
            return func(*args, **kwargs)
        from threadpoolctl import threadpool_limits
        with threadpool_limits(limits=limit, user_api="blas"):
            return func(*args, **kwargs)
    return limited
