"""The library limits the BLAS to one thread for its own calls, whoever calls it (blas.py), and
gives the caller's setting back; FLEXMOTION_BLAS_THREADS changes the limit or turns it off."""

from __future__ import annotations

import numpy  # noqa: F401  (loads the BLAS that threadpoolctl then finds)
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from flexmotion.blas import single_threaded_blas
from flexmotion.errors import InputError


def _blas_threads() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


@single_threaded_blas
def _seen_inside():
    return _blas_threads()


def test_a_decorated_call_runs_on_one_blas_thread_and_restores_the_callers():
    if not _blas_threads():
        pytest.fail("no BLAS found by threadpoolctl: numpy is always linked to one")
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert _seen_inside() == {1}
        assert _blas_threads() == before


def test_the_environment_sets_or_lifts_the_limit(monkeypatch):
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        monkeypatch.setenv("FLEXMOTION_BLAS_THREADS", "0")
        assert _seen_inside() == before                  # left alone
        monkeypatch.setenv("FLEXMOTION_BLAS_THREADS", "2")
        assert _seen_inside() == before                  # the same limit as the caller's
        monkeypatch.setenv("FLEXMOTION_BLAS_THREADS", "two")
        with pytest.raises(InputError, match="FLEXMOTION_BLAS_THREADS"):
            _seen_inside()


def test_the_library_entry_points_are_limited():
    from flexmotion.arm.exact import ExactArm
    from flexmotion.arm.inverse_dynamics import solve
    from flexmotion.arm.simulation import simulate
    from flexmotion.gantry.dynamics import simulate as gantry_simulate
    from flexmotion.gantry.study import run_design
    from flexmotion.gantry.sweep import beta_sweep
    for fn in (simulate, solve, gantry_simulate, run_design, beta_sweep, ExactArm.simulate):
        assert fn.__wrapped__ is not None, fn.__name__
