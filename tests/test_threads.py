"""antid.threads: BLAS limited to one thread inside, restored outside (checked with threadpoolctl's own report)."""
import importlib

from threadpoolctl import threadpool_info, threadpool_limits

from antid.threads import one_blas_thread


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_blas_thread_limits_and_restores():
    importlib.import_module("antid.identification.refine")      # scipy's BLAS loaded too, as identification has it
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert before and all(n == 2 for n in before)
        with one_blas_thread():
            assert all(n == 1 for n in _blas_threads())
            with one_blas_thread():              # nested, as identify → refine_modal
                assert all(n == 1 for n in _blas_threads())
            assert all(n == 1 for n in _blas_threads())
        assert _blas_threads() == before
