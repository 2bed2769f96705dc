"""One BLAS thread for the small dense work of a design and of a modal analysis.

The matrices of a design are small (8 to 320 states): a BLAS thread pool
costs more in start-up and spinning than it gives, and on a shared machine its
spinning threads wait on each other.  Measured on this project's 2-core
machine under load: one `design_controller` call used 0.31x the CPU time with
one BLAS thread, and one monitor cycle took 2.0-2.6 s wall with the default
two threads against 0.23-0.30 s with one.

Under the same load the modal extraction of a 1,000 s record took 1.3 s with
two threads and 0.045 s with one.  The module sits in the base, below every layer
that does numerical work (structures, measure, control), as a policy of the process
rather than of one layer.

The limit is applied with threadpoolctl around the public entry points
(:func:`cmr_kb.control.design_controller`, :func:`cmr_kb.measure.modal_analysis`).  A user who sets the thread count
in the environment (``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` or
``MKL_NUM_THREADS``) keeps it: the limit then does nothing.  The environment is read once,
when this module is imported: a BLAS library reads these variables when it loads, so one set
later changes nothing in this process's pool.  Dask's LocalCluster, for one, sets all three to 1
in the process that starts it (for its workers); read at each call, that had switched the
limit off for the rest of the process, and the results of a simulated test then depended on
whether a campaign had run before it (the extracted frequency of mode 2 moved 3e-7).
"""

from __future__ import annotations

import contextlib
import functools
import os
from typing import Any, Callable, ContextManager, TypeVar

__all__ = ["single_blas_thread", "with_single_blas_thread", "THREAD_VARIABLES", "USER_THREAD_SETTINGS"]

#: Environment variables that, when set, mean the user chose the BLAS thread count.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: The thread counts the user set when the process started (the variables read at import).
USER_THREAD_SETTINGS: dict[str, str] = {name: os.environ[name] for name in THREAD_VARIABLES if os.environ.get(name)}

_controller: Any = None

F = TypeVar("F", bound=Callable[..., Any])


def _get_controller() -> Any:
    """One ThreadpoolController per process: building one inspects every loaded library (3 ms)."""
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


def single_blas_thread() -> ContextManager[Any]:
    """A context in which BLAS uses one thread; a no-op when the user set a thread count."""
    if USER_THREAD_SETTINGS:
        return contextlib.nullcontext()
    return _get_controller().limit(limits=1, user_api="blas")


def with_single_blas_thread(fn: F) -> F:
    """Decorate ``fn`` to run under :func:`single_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
