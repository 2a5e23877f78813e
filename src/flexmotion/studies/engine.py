"""The study engine: a :class:`Study`'s chunks run in-process or on Dask, streamed to Parquet parts.

A study of ``n_items`` items is cut into chunks of ``chunk_size``: chunk ``k`` holds items
``k*chunk_size .. min((k+1)*chunk_size, n_items) - 1``. :func:`run_study` computes the chunks
not yet on disk, in-process (``workers=0``) or on a Dask cluster (a ``LocalCluster`` of
processes by default, or an existing scheduler), and the client writes each chunk's rows,
atomically, to ``out/parts/{name}-{fingerprint[:16]}-{k:06d}.parquet`` as they arrive, holding
at most a few chunks per worker in flight: memory stays flat however many items there are. The
final table ``out/{name}.parquet`` is the parts in chunk order, one row group each, written
with fixed settings and no metadata that varies (no pandas index, no timestamps), so its bytes
are the same whatever the number of workers, the order the chunks finished in, or how many
runs (``resume``) it took.

Faults: a worker that dies (SIGKILL, out of memory) has its chunks rescheduled by Dask (up to
``distributed.scheduler.allowed-failures`` deaths per chunk); Ctrl-C in the client cancels
what is in flight, shuts the cluster down and keeps the finished parts (``resume=True``
completes them); a chunk that raises stops the run with a :class:`~flexmotion.errors.SolverError`
naming it, the finished parts kept.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import re
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from ..errors import InputError, OutputError, SolverError

__all__ = ["Study", "StudyRun", "run_study", "part_name", "ProgressCallback"]

log = logging.getLogger(__name__)

ProgressCallback = Callable[[int, int, float, "float | None", "str | None"], None]
"""``progress(done_items, total_items, elapsed_s, eta_s, dashboard)``: called once when the work
starts (items already done by an earlier run count as done) and after each part is written;
``eta_s`` is None until a chunk has been computed, ``dashboard`` the Dask dashboard's address
or None."""

# Fixed Parquet settings: the same bytes for the same rows (pyarrow writes no timestamps; the
# pandas metadata, which names the pandas version, is dropped for the study's own).
_PARQUET = {"compression": "zstd", "compression_level": 3, "version": "2.6", "data_page_version": "1.0",
            "use_dictionary": True, "write_statistics": True}
_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_PART = re.compile(r"^(?P<name>.+)-(?P<fp>[0-9a-f]{16})-(?P<k>\d{6,})\.parquet$")
_NAME = re.compile(r"^[A-Za-z0-9_.]+$")
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


@runtime_checkable
class Study(Protocol):
    """What :func:`run_study` runs: ``n_items`` independent items in chunks of ``chunk_size``.

    Attributes
    ----------
    name : str
        The study's name, used in file names (letters, digits, ``_`` and ``.``), e.g. ``"montecarlo"``.
    n_items : int
        Number of items (samples), >= 1.
    chunk_size : int
        Items per chunk (one part file each), >= 1.

    Notes
    -----
    The study object is pickled and shipped to the workers, so it must be picklable and its
    class importable there (a module of an installed package). ``run_chunk`` must be pure: the
    same rows for the same range whatever process runs it, and in whatever order.
    """

    name: str
    n_items: int
    chunk_size: int

    def fingerprint(self) -> str:
        """A hex hash (at least 16 digits) of every input that changes the results, including
        ``n_items`` and ``chunk_size``: parts of another fingerprint are never mixed in."""
        ...

    def run_chunk(self, start: int, stop: int):
        """The rows of items ``start`` .. ``stop - 1`` as a pandas DataFrame with an integer
        column ``"sample"``; the same rows whatever process runs it."""
        ...


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    table_path : Path
        The final table, ``out/{name}.parquet``.
    parts : int
        Number of chunks (parts) the table was made of.
    computed : int
        Chunks computed by this run.
    skipped : int
        Chunks found finished on disk (``resume``) and not computed again.
    workers : int
        Workers that ran the chunks (0: in-process).
    wall_time_s : float
        Wall time of the run, s.
    dashboard : str or None
        The Dask dashboard's address while the run lasted, or None.
    """

    table_path: Path
    parts: int
    computed: int
    skipped: int
    workers: int
    wall_time_s: float
    dashboard: str | None

    def table(self):
        """The final table as a pandas DataFrame (read from :attr:`table_path`)."""
        import pandas as pd
        return pd.read_parquet(self.table_path)


def part_name(name: str, fingerprint: str, k: int) -> str:
    """The file name of chunk ``k``'s part: ``{name}-{fingerprint[:16]}-{k:06d}.parquet``.

    Parameters
    ----------
    name : str
        The study's name.
    fingerprint : str
        The study's fingerprint (hex).
    k : int
        The chunk's index.
    """
    return f"{name}-{fingerprint[:16]}-{k:06d}.parquet"


@dataclass(frozen=True)
class _Chunk:
    k: int
    start: int
    stop: int

    @property
    def items(self) -> int:
        return self.stop - self.start

    def __str__(self) -> str:
        return f"chunk {self.k} (items {self.start}..{self.stop - 1})"


def run_study(study: Study, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress: ProgressCallback | None = None, keep_parts: bool = False,
              worker_wait_s: float = 600.0) -> StudyRun:
    """Run ``study`` chunk by chunk and write its table to ``out/{name}.parquet``.

    Parameters
    ----------
    study : Study
        The study (its name, items, chunk size, fingerprint and ``run_chunk``).
    out : str or Path
        The output folder; the parts go to ``out/parts/`` as they arrive.
    workers : int or None
        0: in-process and serial (the reference for identity); None: a Dask ``LocalCluster`` of
        one single-threaded process per core of the machine; K > 0: K such processes. Each
        worker's BLAS runs on one thread.
    scheduler : str or None
        The address of an existing Dask scheduler (``tcp://HOST:PORT``) to run on instead of a
        local cluster; ``workers`` must then be None.
    resume : bool
        Skip the chunks whose parts are already in ``out/parts/`` (a part that is not valid
        Parquet is computed again). Without it, parts on disk are refused.
    progress : callable or None
        ``progress(done_items, total_items, elapsed_s, eta_s, dashboard)``, see
        :data:`ProgressCallback`.
    keep_parts : bool
        Keep ``out/parts/`` after the final table is written (by default its parts are removed:
        the table holds them all, and a ``resume`` of a finished study reads the table).
    worker_wait_s : float
        With ``scheduler``: how long to wait for the first worker to join, s.

    Returns
    -------
    StudyRun
        The table's path, the counts of parts computed and skipped, the workers, the wall time.

    Raises
    ------
    InputError
        A bad argument; parts on disk without ``resume``, or parts of a different study; a
        scheduler that cannot be reached.
    OutputError
        ``out`` cannot be written (checked before any work).
    SolverError
        A chunk raised (the message names the chunk and the error), or its worker died too
        often, or the scheduler has no workers; the finished parts are kept.
    KeyboardInterrupt
        Ctrl-C: what was in flight is cancelled, the cluster shut down, the finished parts kept.
    """
    t0 = time.perf_counter()
    name, n_items, size, fp = _check_study(study)
    workers = _check_workers(workers, scheduler)
    if not isinstance(resume, bool):
        raise InputError(f"resume: must be True or False (got {resume!r})")
    out = Path(out)
    from ..io.writers import check_destination
    check_destination(out, folder=True)
    chunks = [_Chunk(k, s, min(s + size, n_items)) for k, s in enumerate(range(0, n_items, size))]
    table_path = out / f"{name}.parquet"
    parts_dir = out / "parts"

    if resume and not _part_files(parts_dir) and _finished_table(table_path, name, fp, n_items):
        _report(progress, n_items, n_items, time.perf_counter() - t0, 0.0, None)
        return StudyRun(table_path, len(chunks), 0, len(chunks), 0, time.perf_counter() - t0, None)

    done = _finished_parts(parts_dir, name, fp, chunks, resume)
    try:
        parts_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{str(parts_dir)!r} cannot be made: {exc.strerror or exc}") from None
    _remove_temporaries(parts_dir)
    _remove_temporaries(out, f".{name}.parquet.")
    todo = [c for c in chunks if c.k not in done]
    tracker = _Tracker(progress, n_items, sum(c.items for c in chunks if c.k in done), t0)
    used, dashboard = 0, None
    if todo:
        if workers == 0:
            tracker.start(None)
            for c in todo:
                try:
                    df = _compute_chunk(study, c.start, c.stop)
                except Exception as exc:            # noqa: BLE001  (the chunk's own error, whatever it is)
                    raise SolverError(f"{c} failed: {_one_line(exc)}") from exc
                _write_part(parts_dir, name, fp, c, df)
                tracker.part(c)
        else:
            with _dask_client(workers, scheduler, worker_wait_s) as (client, used, dashboard):
                tracker.start(dashboard)
                _run_on_dask(client, study, todo, parts_dir, name, fp, tracker)
    _assemble(table_path, parts_dir, name, fp, chunks, n_items, size)
    if not keep_parts:
        for c in chunks:
            with contextlib.suppress(FileNotFoundError):
                (parts_dir / part_name(name, fp, c.k)).unlink()
        with contextlib.suppress(OSError):
            parts_dir.rmdir()
    return StudyRun(table_path, len(chunks), len(todo), len(chunks) - len(todo), used,
                    time.perf_counter() - t0, dashboard)


# --- checks ------------------------------------------------------------------------------------


def _check_study(study) -> tuple[str, int, int, str]:
    for attr in ("name", "n_items", "chunk_size", "fingerprint", "run_chunk"):
        if not hasattr(study, attr):
            raise InputError(f"study: {type(study).__name__} has no {attr!r} (see flexmotion.studies.Study)")
    name = study.name
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"study.name: letters, digits, '_' and '.' only (got {name!r})")
    values = []
    for key in ("n_items", "chunk_size"):
        value = getattr(study, key)
        if isinstance(value, bool) or not hasattr(value, "__index__") or int(value) < 1:
            raise InputError(f"study.{key}: must be a whole number >= 1 (got {value!r})")
        values.append(int(value))
    fp = study.fingerprint()
    if not isinstance(fp, str) or not re.fullmatch(r"[0-9a-f]{16,}", fp):
        raise InputError(f"study.fingerprint(): must be at least 16 lower-case hex digits (got {fp!r})")
    return name, values[0], values[1], fp


def _check_workers(workers, scheduler) -> int | None:
    if workers is not None and (isinstance(workers, bool) or not hasattr(workers, "__index__") or int(workers) < 0):
        raise InputError(f"--workers: must be a whole number >= 0 (got {workers!r})")
    if scheduler is None:
        return _machine_cores() if workers is None else int(workers)
    if workers is not None:
        raise InputError(f"--workers {workers} and --scheduler: give one or the other (the scheduler's "
                         "cluster has its own workers)")
    if not isinstance(scheduler, str) or not re.fullmatch(rf"({'|'.join(_SCHEMES)})://\S+", scheduler):
        raise InputError(f"--scheduler: an address such as tcp://HOST:PORT (got {scheduler!r})")
    return None


def _machine_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))     # the cores this process may use (a batch job's)
    except AttributeError:                              # not on Linux
        return max(1, os.cpu_count() or 1)


# --- parts on disk ----------------------------------------------------------------------------


def _part_files(parts_dir: Path) -> list[tuple[Path, re.Match]]:
    if not parts_dir.is_dir():
        return []
    found = []
    for path in sorted(parts_dir.iterdir()):
        m = _PART.match(path.name)
        if m and path.is_file():
            found.append((path, m))
    return found


def _part_metadata(path: Path) -> dict | None:
    """A part's own record (study, fingerprint, range), or None if it is not readable Parquet."""
    import pyarrow.parquet as pq
    try:
        meta = pq.read_metadata(path).metadata or {}
    except (OSError, ValueError) as exc:        # pyarrow.ArrowInvalid is a ValueError
        log.debug("part %s is not valid Parquet (%s): it is computed again", path, exc)
        return None
    return {k.decode(): v.decode() for k, v in meta.items() if k.startswith(b"flexmotion.")}


def _finished_parts(parts_dir: Path, name: str, fp: str, chunks: list[_Chunk], resume: bool) -> set[int]:
    """The chunks whose parts are finished on disk; InputError for parts of another study, or
    any parts without ``resume``."""
    found = _part_files(parts_dir)
    for _path, m in found:
        if m["name"] != name or m["fp"] != fp[:16]:
            other = m["fp"] if m["name"] == name else f"{m['name']} {m['fp']}"
            raise InputError(f"--resume: {parts_dir} holds parts of a different study (inputs changed: {other} vs "
                             f"{fp[:16]}); use another --out or remove them")
    if found and not resume:
        raise InputError(f"--resume: {parts_dir} holds {len(found)} finished parts of this study; give --resume "
                         "to complete them, or another --out")
    done = set()
    for path, m in found:
        k = int(m["k"])
        meta = _part_metadata(path)
        if meta is None:
            continue
        span = (meta.get("flexmotion.start"), meta.get("flexmotion.stop"))
        if k >= len(chunks) or meta.get("flexmotion.fingerprint") != fp or \
                span != (str(chunks[k].start), str(chunks[k].stop)):
            raise InputError(f"--resume: {parts_dir} holds parts of a different study (inputs changed: "
                             f"{meta.get('flexmotion.fingerprint', '?')[:16]} vs {fp[:16]}, {path.name}); use another "
                             "--out or remove them")
        done.add(k)
    return done


def _finished_table(table_path: Path, name: str, fp: str, n_items: int) -> bool:
    meta = _part_metadata(table_path) if table_path.is_file() else None
    return bool(meta) and meta.get("flexmotion.fingerprint") == fp and meta.get("flexmotion.items") == str(n_items)


def _remove_temporaries(folder: Path, prefix: str = ".") -> None:
    """Temporary files of a client that was killed while writing a part (or the table)."""
    for path in folder.glob(f"{prefix}*.parquet.tmp"):
        with contextlib.suppress(OSError):
            path.unlink()


def _to_arrow(df, what: str, meta: dict[str, str]):
    import pandas as pd
    import pyarrow as pa
    if not isinstance(df, pd.DataFrame):
        raise SolverError(f"{what}: run_chunk returned {type(df).__name__}, not a pandas DataFrame")
    if "sample" not in df.columns:
        raise SolverError(f"{what}: run_chunk's table has no 'sample' column")
    try:
        table = pa.Table.from_pandas(df, preserve_index=False)
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise SolverError(f"{what}: its table cannot be written as Parquet: {_one_line(exc)}") from exc
    return table.replace_schema_metadata({k: str(v) for k, v in meta.items()})


@contextlib.contextmanager
def _atomic(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path``, moved onto it (os.replace) when the block succeeds."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".parquet.tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"writing {str(path)!r} failed: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _write_part(parts_dir: Path, name: str, fp: str, c: _Chunk, df) -> None:
    import pyarrow.parquet as pq
    table = _to_arrow(df, str(c), {"flexmotion.study": name, "flexmotion.fingerprint": fp, "flexmotion.chunk": c.k,
                                   "flexmotion.start": c.start, "flexmotion.stop": c.stop})
    with _atomic(parts_dir / part_name(name, fp, c.k)) as tmp:
        pq.write_table(table, tmp, row_group_size=max(1, table.num_rows), **_PARQUET)


def _assemble(table_path: Path, parts_dir: Path, name: str, fp: str, chunks: list[_Chunk], n_items: int,
              size: int) -> None:
    """The parts, in chunk order, one row group each, into ``table_path`` (atomically)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    meta = {"flexmotion.study": name, "flexmotion.fingerprint": fp, "flexmotion.items": str(n_items),
            "flexmotion.chunk_size": str(size)}
    schema = None
    with _atomic(table_path) as tmp:
        writer = None
        try:
            for c in chunks:
                table = pq.read_table(parts_dir / part_name(name, fp, c.k)).replace_schema_metadata(None)
                if schema is None:
                    schema = table.schema
                    writer = pq.ParquetWriter(tmp, schema.with_metadata(meta), **_PARQUET)
                elif not table.schema.equals(schema):
                    try:
                        table = table.select(schema.names).cast(schema)
                    except (pa.ArrowException, KeyError, ValueError) as exc:
                        raise SolverError(f"{c}: its columns differ from chunk 0's ({_one_line(exc)}); the study's "
                                          "chunks must all have the same columns and types") from exc
                writer.write_table(table.replace_schema_metadata(meta), row_group_size=max(1, table.num_rows))
        finally:
            if writer is not None:
                writer.close()


# --- computing --------------------------------------------------------------------------------


def _compute_chunk(study, start: int, stop: int):
    """``study.run_chunk(start, stop)`` with the BLAS on flexmotion's thread count (one by
    default): run on the workers, and in-process for ``workers=0``."""
    from ..blas import blas_threads
    limit = blas_threads()
    if limit is None:
        return study.run_chunk(start, stop)
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=limit, user_api="blas"):
        return study.run_chunk(start, stop)


class _Tracker:
    """Counts the finished items and calls the progress callback."""

    def __init__(self, callback, total: int, done: int, t0: float):
        self.callback, self.total, self.done, self.t0 = callback, total, done, t0
        self.computed = 0
        self.dashboard = None
        self.t_start = t0

    def start(self, dashboard: str | None) -> None:
        self.dashboard = dashboard
        self.t_start = time.perf_counter()
        _report(self.callback, self.done, self.total, self.t_start - self.t0, None, dashboard)

    def part(self, c: _Chunk) -> None:
        self.done += c.items
        self.computed += c.items
        now = time.perf_counter()
        rate = self.computed / max(now - self.t_start, 1e-9)
        _report(self.callback, self.done, self.total, now - self.t0, (self.total - self.done) / rate, self.dashboard)


def _report(callback, done, total, elapsed, eta, dashboard) -> None:
    if callback is not None:
        callback(done, total, elapsed, eta, dashboard)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _run_on_dask(client, study, todo: list[_Chunk], parts_dir: Path, name: str, fp: str, tracker: _Tracker) -> None:
    """Submit the chunks with a bounded look-ahead (4 per worker thread), write each part as
    it arrives; on any exception (a chunk's error, Ctrl-C) cancel what is in flight."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    token = uuid.uuid4().hex[:8]
    pending = iter(todo)
    inflight: dict = {}
    queue = as_completed()

    def lookahead() -> int:
        try:
            return 4 * max(1, sum(client.nthreads().values()))
        except Exception:           # noqa: BLE001  (a scheduler that does not answer: keep the pace)
            return 4

    def fill() -> None:
        limit = lookahead()
        while len(inflight) < limit:
            c = next(pending, None)
            if c is None:
                return
            future = client.submit(_compute_chunk, study, c.start, c.stop, key=f"{name}-{c.k:06d}-{token}",
                                   retries=0)
            inflight[future] = c
            queue.add(future)

    try:
        fill()
        for future in queue:
            c = inflight.pop(future)
            try:
                df = future.result()
            except KilledWorker as exc:
                raise SolverError(f"{c}: its worker died each time it ran it ({_one_line(exc)}); a chunk may "
                                  "need more memory than a worker has") from exc
            except Exception as exc:            # noqa: BLE001  (the chunk's own error, whatever it is)
                raise SolverError(f"{c} failed: {_one_line(exc)}") from exc
            future.release()
            _write_part(parts_dir, name, fp, c, df)
            del df
            tracker.part(c)
            fill()
    except BaseException:
        if inflight:
            with contextlib.suppress(Exception):
                client.cancel(list(inflight), force=True)
        raise


class _DaskToDebug(logging.Handler):
    """Dask's own log records (a worker that died, a task rescheduled) as debug records of
    flexmotion's logger, while the terminal handlers of Dask are silenced."""

    def emit(self, record: logging.LogRecord) -> None:
        log.debug("dask %s: %s", record.name, record.getMessage())


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    loggers = [logging.getLogger(n) for n in ("distributed", "bokeh", "tornado")]
    handler = _DaskToDebug(logging.DEBUG)
    with contextlib.ExitStack() as stack:
        for logger in loggers:
            for h in logger.handlers:
                if isinstance(h, logging.StreamHandler):
                    stack.callback(h.setLevel, h.level)
                    h.setLevel(logging.CRITICAL + 1)
        dask_log = logging.getLogger("distributed")
        dask_log.addHandler(handler)
        stack.callback(dask_log.removeHandler, handler)
        yield


def _dashboard(client) -> str | None:
    """The dashboard's address, or None when the scheduler runs none (bokeh missing, turned off)."""
    try:
        if "dashboard" not in client.scheduler_info(n_workers=0).get("services", {}):
            return None
        return client.dashboard_link or None
    except Exception:       # noqa: BLE001  (no address to show is no reason to stop)
        return None


@contextlib.contextmanager
def _dask_client(workers: int | None, scheduler: str | None, worker_wait_s: float):
    """A Dask client on a new LocalCluster (``workers`` processes) or on ``scheduler``; yields
    ``(client, workers, dashboard)`` and shuts down what it started."""
    import dask
    from distributed import Client, LocalCluster

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    environ.update({var: 1 for var in _BLAS_VARS})
    with _quiet_dask(), contextlib.ExitStack() as stack:
        if scheduler is None:
            # the statistical profiler samples each task's stack every 10 ms, holding the GIL: on
            # these pure-Python chunks it cost about 10 % (300 Monte Carlo samples, 1 worker)
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ,
                                  "distributed.worker.profile.enabled": False}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=":0", silence_logs=logging.CRITICAL,
                                       preload=["flexmotion.studies.worker"])
            stack.callback(_close, cluster)
            client = Client(cluster)
            stack.callback(_close, client)
            used = workers
        else:
            try:
                client = Client(scheduler)      # distributed.comm.timeouts.connect (30 s)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {scheduler}: cannot connect ({_one_line(exc)})") from None
            stack.callback(_close, client)
            try:
                client.wait_for_workers(1, timeout=worker_wait_s)
            except (TimeoutError, OSError):
                raise SolverError(f"--scheduler {scheduler}: no worker joined in {worker_wait_s:g} s; start some "
                                  "(docs/studies_cluster.md)") from None
            used = len(client.scheduler_info(n_workers=-1)["workers"])
        # without bokeh, the scheduler's web server has no dashboard pages (only /health, /metrics)
        local_bokeh = importlib.util.find_spec("bokeh") is not None
        yield client, used, _dashboard(client) if scheduler is not None or local_bokeh else None


def _close(closable) -> None:
    """Close a client or cluster quickly, whatever state the run left it in."""
    try:
        closable.close(timeout=10)
    except Exception as exc:        # noqa: BLE001  (closing after a failure must not hide the failure)
        log.debug("closing %s: %s", type(closable).__name__, exc)

