"""A study of seeded random numbers: a check of a cluster and of the study engine.

:class:`DemoStudy` computes nothing physical. Each item's numbers come from its own stream,
``numpy.random.default_rng(numpy.random.SeedSequence(seed, spawn_key=(i,)))``, so an item's row
depends on the seed and its index alone, whatever process computes it: the property every real
study must have for its final table to be the same bytes on any cluster. An optional sleep per
item (``delay``, and a longer one for chosen chunks) makes a run last long enough to kill a
worker or press Ctrl-C in the middle, and to make chunks finish out of order; it does not change
the rows, so it is not part of the fingerprint::

    from flexmotion.studies import DemoStudy, run_study
    run = run_study(DemoStudy(n_items=10_000, chunk_size=500), "out/demo", scheduler="tcp://head:8786")
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["DemoStudy"]


@dataclass(frozen=True)
class DemoStudy:
    """Seeded random numbers per item, in chunks (see the module's docstring).

    Parameters
    ----------
    n_items : int
        Number of items (samples), >= 1.
    chunk_size : int
        Items per chunk, >= 1.
    seed : int
        The root seed, >= 0; item ``i`` draws from ``SeedSequence(seed, spawn_key=(i,))``.
    delay : float
        Seconds of sleep per item (0: none); does not change the rows.
    slow_chunks : tuple of (int, float)
        ``(chunk, seconds)`` pairs: an extra sleep for those chunks, so that they finish after
        later ones.
    name : str
        The study's name (file names); ``"demo"``.

    Notes
    -----
    Each row holds ``sample`` (the item's index), ``normal`` (a standard normal draw),
    ``uniform`` (in [0, 1)), ``count`` (a Poisson draw of mean 3) and ``label`` (``"a"``, ``"b"``
    or ``"c"``, drawn), so the table has integer, float and text columns.
    """

    n_items: int
    chunk_size: int = 100
    seed: int = 0
    delay: float = 0.0
    slow_chunks: tuple = ()
    name: str = field(default="demo")

    def __post_init__(self):
        for key in ("n_items", "chunk_size"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"{key}: must be a whole number >= 1 (got {value!r})")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"seed: must be a whole number >= 0 (got {self.seed!r})")
        if not (self.delay >= 0):
            raise InputError(f"delay: must be >= 0 s (got {self.delay!r})")

    def fingerprint(self) -> str:
        """The SHA-256 (hex) of every input that changes the rows: the seed, the number of items,
        the chunk size and the generator's version (not the sleeps)."""
        inputs = {"study": "demo", "version": 1, "seed": int(self.seed), "n_items": int(self.n_items),
                  "chunk_size": int(self.chunk_size), "numpy_bit_generator": "PCG64"}
        return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()

    def run_chunk(self, start: int, stop: int):
        """The rows of items ``start`` .. ``stop - 1``, one per item, as a pandas DataFrame.

        Parameters
        ----------
        start, stop : int
            The chunk's item range, ``0 <= start < stop <= n_items``.
        """
        import pandas as pd
        extra = dict(self.slow_chunks).get(start // self.chunk_size, 0.0)
        rows = {"sample": [], "normal": [], "uniform": [], "count": [], "label": []}
        for i in range(start, stop):
            rng = np.random.default_rng(np.random.SeedSequence(int(self.seed), spawn_key=(i,)))
            rows["sample"].append(i)
            rows["normal"].append(rng.standard_normal())
            rows["uniform"].append(rng.random())
            rows["count"].append(int(rng.poisson(3.0)))
            rows["label"].append("abc"[int(rng.integers(3))])
            if self.delay:
                time.sleep(self.delay)
        if extra:
            time.sleep(extra)
        return pd.DataFrame({"sample": np.asarray(rows["sample"], np.int64),
                             "normal": np.asarray(rows["normal"], np.float64),
                             "uniform": np.asarray(rows["uniform"], np.float64),
                             "count": np.asarray(rows["count"], np.int64),
                             "label": pd.Series(rows["label"], dtype=object)})
