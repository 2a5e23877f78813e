"""The study engine (issue 12, section 4): chunks in-process or on a real Dask cluster, parts
streamed to disk, a final table whose bytes do not depend on how it was computed, and nothing
lost to a killed worker, a Ctrl-C or a failing chunk.

The reference for every identity is the in-process run (``workers=0``) of the same study; the
studies' rows are seeded per item (DemoStudy), and the sleeps that make chunks slow or finish
out of order are not part of the rows. A hung cluster fails the test (``deadline``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from study_support import FailingStudy, deadline, digest

from flexmotion.errors import InputError, OutputError, SolverError
from flexmotion.studies import DemoStudy, StudyRun, part_name, run_study

HERE = Path(__file__).resolve().parent
VENV_BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The bytes of the in-process run of DemoStudy(n, chunk, seed), computed once each."""
    cache = {}

    def get(n_items, chunk_size, seed=0):
        key = (n_items, chunk_size, seed)
        if key not in cache:
            out = tmp_path_factory.mktemp("reference")
            run = run_study(DemoStudy(n_items=n_items, chunk_size=chunk_size, seed=seed), out, workers=0)
            cache[key] = digest(run.table_path)
        return cache[key]
    return get


def _samples_once(run: StudyRun, n_items: int) -> None:
    samples = run.table()["sample"].to_numpy()
    np.testing.assert_array_equal(np.sort(samples), np.arange(n_items))      # each sample present once


# --- in-process: the reference's own properties ------------------------------------------------


def test_in_process_run_writes_the_parts_in_order_with_the_study_rows(tmp_path):
    study = DemoStudy(n_items=250, chunk_size=100, seed=7)
    calls = []
    run = run_study(study, tmp_path, workers=0, progress=lambda *a: calls.append(a))
    assert (run.parts, run.computed, run.skipped, run.workers, run.dashboard) == (3, 3, 0, 0, None)
    assert run.table_path == tmp_path / "demo.parquet"
    table = run.table()
    # an independent account of the rows: item i's stream, drawn here in the same order
    rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(123,)))
    row = table.iloc[123]
    assert (row["sample"], row["normal"], row["uniform"], row["count"]) == \
        (123, rng.standard_normal(), rng.random(), rng.poisson(3.0))
    np.testing.assert_array_equal(table["sample"], np.arange(250))
    meta = pq.read_metadata(run.table_path)
    assert [meta.row_group(i).num_rows for i in range(meta.num_row_groups)] == [100, 100, 50]  # one per part
    schema_meta = pq.read_schema(run.table_path).metadata
    assert b"pandas" not in schema_meta                          # no metadata naming a version or an index
    assert schema_meta[b"flexmotion.fingerprint"] == study.fingerprint().encode()
    assert [c[:2] for c in calls] == [(0, 250), (100, 250), (200, 250), (250, 250)]
    assert calls[0][3] is None and calls[-1][3] == 0.0
    assert not (tmp_path / "parts").exists()                     # the table holds the parts


def test_the_table_bytes_do_not_depend_on_the_chunk_arrival_or_the_run(tmp_path, reference):
    run = run_study(DemoStudy(n_items=250, chunk_size=100), tmp_path / "a", workers=0, keep_parts=True)
    assert digest(run.table_path) == reference(250, 100)
    names = sorted(p.name for p in (tmp_path / "a" / "parts").iterdir())
    fp = DemoStudy(n_items=250, chunk_size=100).fingerprint()
    assert names == [part_name("demo", fp, k) for k in range(3)] and names[0] == f"demo-{fp[:16]}-000000.parquet"


def test_resume_skips_finished_parts_and_redoes_a_broken_one(tmp_path, reference):
    study = DemoStudy(n_items=500, chunk_size=100)
    run_study(study, tmp_path, workers=0, keep_parts=True)
    parts = tmp_path / "parts"
    (parts / part_name("demo", study.fingerprint(), 1)).unlink()
    (parts / part_name("demo", study.fingerprint(), 3)).write_bytes(b"PAR1 half a file")   # not Parquet
    (tmp_path / "demo.parquet").unlink()
    with pytest.raises(InputError, match=r"^--resume: .*parts holds 4 finished parts of this study; give --resume"):
        run_study(study, tmp_path, workers=0)
    run = run_study(study, tmp_path, workers=0, resume=True)
    assert (run.computed, run.skipped) == (2, 3)
    assert digest(run.table_path) == reference(500, 100)
    again = run_study(study, tmp_path, workers=0, resume=True)           # finished: the table is read, not redone
    assert (again.computed, again.skipped) == (0, 5) and digest(again.table_path) == reference(500, 100)


def test_parts_of_another_study_are_refused(tmp_path):
    first, changed = DemoStudy(n_items=300, chunk_size=100, seed=1), DemoStudy(n_items=300, chunk_size=100, seed=2)
    run_study(first, tmp_path, workers=0, keep_parts=True)
    (tmp_path / "parts" / part_name("demo", first.fingerprint(), 2)).unlink()
    old, new = first.fingerprint(), changed.fingerprint()
    for resume in (False, True):
        with pytest.raises(InputError, match=rf"^--resume: .* holds parts of a different study \(inputs changed: "
                                             rf"{old[:16]} vs {new[:16]}\); use another --out or remove them$"):
            run_study(changed, tmp_path, workers=0, resume=resume)
    assert len(list((tmp_path / "parts").glob("*.parquet"))) == 2               # nothing touched


def test_bad_arguments_are_refused_before_any_work(tmp_path):
    study = DemoStudy(n_items=10)
    with pytest.raises(InputError, match=r"^--workers 2 and --scheduler: give one or the other"):
        run_study(study, tmp_path, workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(InputError, match=r"^--scheduler: an address such as tcp://HOST:PORT"):
        run_study(study, tmp_path, scheduler="localhost:8786")
    with pytest.raises(InputError, match=r"^--workers: must be a whole number >= 0"):
        run_study(study, tmp_path, workers=-1)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        run_study(study, blocker, workers=0)
    with pytest.raises(InputError, match="n_items: must be a whole number >= 1"):
        DemoStudy(n_items=0)
    assert list(tmp_path.iterdir()) == [blocker]


def test_a_chunk_that_raises_stops_the_run_in_process(tmp_path):
    study = FailingStudy(n_items=500, chunk_size=100, fail_chunk=3)
    with pytest.raises(SolverError, match=r"^chunk 3 \(items 300\.\.399\) failed: ValueError: bad sample 300"):
        run_study(study, tmp_path, workers=0)
    kept = sorted(p.name[-14:-8] for p in (tmp_path / "parts").glob("*.parquet"))
    assert kept == ["000000", "000001", "000002"] and not (tmp_path / "demo.parquet").exists()


# --- on a real cluster ---------------------------------------------------------------------------


@pytest.mark.slow
def test_a_local_cluster_gives_the_bytes_of_the_in_process_run_whatever_order_chunks_finish(tmp_path, reference):
    # chunk 0 and 1 sleep long: they finish after the later chunks, yet the table is the same bytes
    study = DemoStudy(n_items=2000, chunk_size=100, slow_chunks=((0, 2.0), (1, 1.0)))
    calls = []
    with deadline(90):
        run = run_study(study, tmp_path, workers=2, keep_parts=True, progress=lambda *a: calls.append(a))
    assert (run.workers, run.computed, run.parts) == (2, 20, 20)
    assert digest(run.table_path) == reference(2000, 100)
    parts = tmp_path / "parts"
    fp = study.fingerprint()
    mtime = [(parts / part_name("demo", fp, k)).stat().st_mtime_ns for k in range(20)]
    assert sum(m < mtime[0] for m in mtime[1:]) >= 10      # chunk 0 really was written after most others
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[-1] == 2000 and len(calls) == 21
    assert run.dashboard is None or run.dashboard.startswith("http")


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_nothing(tmp_path, reference):
    from distributed import default_client
    study = DemoStudy(n_items=1600, chunk_size=50, delay=0.004)       # 32 chunks of 0.2 s
    killed = {}

    def kill_one(done, total, elapsed, eta, dashboard):
        if killed or done < 200:
            return
        client = default_client()
        busy = [addr for addr, keys in client.processing().items() if keys]
        pids = client.run(os.getpid)
        os.kill(pids[busy[0]], signal.SIGKILL)
        killed.update(addr=busy[0], done=done, busy=len(client.processing()[busy[0]]))

    with deadline(120):
        run = run_study(study, tmp_path, workers=2, progress=kill_one)
    assert killed and killed["done"] < 1600 and killed["busy"] >= 1       # killed while it held chunks
    assert run.computed == 32
    _samples_once(run, 1600)
    assert digest(run.table_path) == reference(1600, 50)


@pytest.mark.slow
def test_ctrl_c_keeps_the_parts_and_resume_completes_them(tmp_path, reference):
    out = tmp_path / "out"
    n_items, chunk = 3000, 50                                           # 60 chunks of 0.25 s: ~8 s on 2 workers
    proc = subprocess.Popen([sys.executable, str(HERE / "study_support.py"), str(out), str(n_items), str(chunk),
                             "0.005"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=HERE.parent)
    try:
        t_end = time.monotonic() + 60
        while len(list((out / "parts").glob("*.parquet"))) < 4:
            assert proc.poll() is None and time.monotonic() < t_end, "the driver did not write parts"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)          # as a terminal's Ctrl-C: the client and its workers
        t_int = time.monotonic()
        stdout, stderr = proc.communicate(timeout=30)
        stop_s = time.monotonic() - t_int
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, (stdout, stderr)
    assert stop_s < 20, f"the client took {stop_s:.1f} s to stop"
    kept = len(list((out / "parts").glob("*.parquet")))
    assert f"interrupted: {kept} parts kept" in stdout
    assert 4 <= kept < n_items // chunk
    assert not list((out / "parts").glob(".*")), "a temporary part was left behind"
    assert "Traceback" not in stderr and "distributed." not in stderr, stderr      # dask stayed quiet
    for _ in range(100):                            # no worker outlives its client
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("processes of the interrupted run are still alive")
    study = DemoStudy(n_items=n_items, chunk_size=chunk)
    with pytest.raises(InputError, match=rf"holds {kept} finished parts of this study; give --resume"):
        run_study(study, out, workers=0)
    with pytest.raises(InputError, match=r"holds parts of a different study"):
        run_study(DemoStudy(n_items=n_items, chunk_size=chunk, seed=5), out, workers=0, resume=True)
    with deadline(60):
        run = run_study(study, out, workers=2, resume=True)           # the rest, on a cluster again
    assert (run.skipped, run.computed) == (kept, n_items // chunk - kept)
    assert digest(run.table_path) == reference(n_items, chunk)


@pytest.mark.slow
def test_a_chunk_that_raises_on_a_worker_stops_the_run_and_keeps_the_parts(tmp_path):
    # FailingStudy lives in tests/: the workers import it, which is the sys.path claim of study_support
    study = FailingStudy(n_items=1000, chunk_size=100, fail_chunk=3, fail_after=1.0)
    with deadline(60), pytest.raises(SolverError, match=r"^chunk 3 \(items 300\.\.399\) failed: ValueError: bad "
                                                         r"sample 300 \(injected\)$"):
        run_study(study, tmp_path, workers=2)
    kept = {int(p.name[-14:-8]) for p in (tmp_path / "parts").glob("*.parquet")}
    assert {0, 1, 2} <= kept and 3 not in kept and not (tmp_path / "demo.parquet").exists()
    for p in (tmp_path / "parts").glob("*.parquet"):
        assert pq.read_metadata(p).num_rows == 100


@pytest.mark.slow
def test_an_existing_scheduler_and_workers_started_by_hand(tmp_path, reference):
    dask_cli = VENV_BIN / "dask"
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([str(dask_cli), "worker", "--nthreads", "1", "--nworkers", "2",
                                       "--preload", "flexmotion.studies.worker", "--no-dashboard",
                                       "--scheduler-file", str(sched_file)],
                                      env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        t_end = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert time.monotonic() < t_end and procs[0].poll() is None, "the scheduler did not start"
            time.sleep(0.1)
        import json
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with deadline(90):
            run = run_study(DemoStudy(n_items=1200, chunk_size=100, slow_chunks=((0, 0.5),)), tmp_path / "out",
                            scheduler=address, worker_wait_s=60)
        assert run.workers >= 1 and run.computed == 12
        assert digest(run.table_path) == reference(1200, 100)
        import dask
        with dask.config.set({"distributed.comm.timeouts.connect": "2s"}), \
                pytest.raises(InputError, match=r"^--scheduler tcp://127\.0\.0\.1:1: cannot connect"):
            run_study(DemoStudy(n_items=10), tmp_path / "none", scheduler="tcp://127.0.0.1:1")
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_the_demo_rows_are_the_same_in_any_chunking():
    a = DemoStudy(n_items=300, chunk_size=100).run_chunk(100, 200)
    b = DemoStudy(n_items=300, chunk_size=7).run_chunk(100, 200)
    pd.testing.assert_frame_equal(a, b)
    assert DemoStudy(n_items=300, chunk_size=100).fingerprint() != DemoStudy(n_items=300, chunk_size=7).fingerprint()
    assert DemoStudy(n_items=300, delay=1.0).fingerprint() == DemoStudy(n_items=300).fingerprint()
