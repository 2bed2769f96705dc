"""The one-BLAS-thread limit of design and modal analysis, read back through threadpoolctl."""

import numpy as np  # noqa: F401  (loads the BLAS libraries threadpoolctl inspects)
import scipy.linalg  # noqa: F401
import threadpoolctl

from cmr_kb import threads
from cmr_kb.threads import THREAD_VARIABLES, single_blas_thread, with_single_blas_thread


def _blas_threads():
    return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]


def _clear(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(threads, "USER_THREAD_SETTINGS", {})


def test_one_thread_inside_and_the_pool_restored_after(monkeypatch):
    _clear(monkeypatch)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert before and all(n == 2 for n in before)
        with single_blas_thread():
            assert all(n == 1 for n in _blas_threads())
        assert _blas_threads() == before

        @with_single_blas_thread
        def inside():
            return _blas_threads()

        assert all(n == 1 for n in inside())
        assert inside.__name__ == "inside"


def test_a_thread_count_set_in_the_environment_is_kept(monkeypatch):
    _clear(monkeypatch)
    monkeypatch.setattr(threads, "USER_THREAD_SETTINGS", {"OPENBLAS_NUM_THREADS": "2"})
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        with single_blas_thread():
            assert all(n == 2 for n in _blas_threads())


def test_a_variable_set_after_start_up_does_not_switch_the_limit_off(monkeypatch):
    # What Dask's LocalCluster does in the process that starts it: the pool of this process
    # keeps its size (BLAS read the variable when it loaded), so the limit must still apply.
    _clear(monkeypatch)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        assert all(n == 2 for n in _blas_threads())
        with single_blas_thread():
            assert all(n == 1 for n in _blas_threads())
