"""BLAS threading for antid's many small dense solves.

Identification and refinement do thousands of small matrix products and factorisations: BLAS
threads only contend there (on a loaded machine many times slower), and antid runs
independent stages on the second core instead. ``threadpoolctl.threadpool_limits`` finds the
loaded BLAS libraries anew on every call, which costs milliseconds; one
``ThreadpoolController``, found once, limits them at a small fraction of that.
"""
from __future__ import annotations

import threading
from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

_controller: ThreadpoolController | None = None
_lock = threading.Lock()


def one_blas_thread() -> AbstractContextManager:
    """Context manager limiting BLAS to one thread. The libraries are those loaded at the first
    call (numpy's and scipy's BLAS: ``antid.identification.refine`` imports scipy.linalg before any call)."""
    global _controller
    with _lock:
        if _controller is None:
            _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
