"""A Dask worker preload for flexmotion's studies: one BLAS thread, and Ctrl-C left to the client.

:func:`~flexmotion.studies.run_study` loads it into the workers of the local cluster it starts.
Give it to workers started by hand too (``dask worker --preload flexmotion.studies.worker ...``,
see docs/studies_cluster.md): it limits the loaded BLAS to ``FLEXMOTION_BLAS_THREADS`` threads
(default 1; the chunks are limited again each time they run), and makes the worker process
ignore SIGINT. A Ctrl-C in a terminal reaches every process of its foreground group, the
workers of a local cluster among them; the client cancels the work and closes the workers
itself, and a worker that died of the signal first would only print a traceback and be
restarted by its nanny meanwhile.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["dask_setup"]


def dask_setup(worker) -> None:
    """Called by Dask in the worker process when the worker starts (the preload protocol).

    Parameters
    ----------
    worker : distributed.Worker
        The worker being started (not used).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    from ..blas import blas_threads
    limit = blas_threads()
    if limit is not None:
        from threadpoolctl import threadpool_limits
        threadpool_limits(limits=limit, user_api="blas")
