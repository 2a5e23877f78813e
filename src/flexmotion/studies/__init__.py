"""Studies at scale: many independent runs in chunks, on Dask, resumable, nothing lost (issue 12).

A *study* (:class:`Study`) is a number of independent items (the samples of a Monte Carlo, the
points of a sweep, the moves of a batch) that it computes chunk by chunk, as a pandas table of
rows per chunk. :func:`run_study` runs one: in-process (``workers=0``, the reference), on a local
Dask cluster sized to the machine (the default), or on an existing Dask cluster (``scheduler=``);
each chunk's rows are written to ``out/parts/`` as they arrive and the final table,
``out/{name}.parquet``, is the same bytes however the study was run. ``docs/studies_cluster.md``
says how to run on several machines, a batch system or Kubernetes.

Modules
-------
engine  The :class:`Study` protocol, :func:`run_study` and its :class:`StudyRun`.
fingerprint  :func:`canonical` and :func:`fingerprint_of`: a study's inputs hashed exactly.
demo    :class:`DemoStudy`, a study of seeded random numbers for checking a cluster and the engine.
worker  A Dask worker preload: one BLAS thread, SIGINT left to the client.
"""

from __future__ import annotations

from .demo import DemoStudy
from .engine import Study, StudyRun, part_name, run_study
from .fingerprint import canonical, fingerprint_of

__all__ = ["Study", "StudyRun", "run_study", "part_name", "DemoStudy", "canonical", "fingerprint_of", "engine", "demo",
           "fingerprint", "worker"]

from . import demo, engine, fingerprint, worker  # noqa: E402  (the submodules as attributes, after the names they hold)
