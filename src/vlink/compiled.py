"""Compiled kernels: numba's ``njit`` with the project's settings, in one place.

A control step on a 12-variable stack is mostly numpy's per-call overhead around small
arrays (README "Performance"): dozens of calls of a microsecond or more, each on a
handful of numbers. A kernel compiled by numba does the same arithmetic in one call.
numba imports SciPy itself when it is installed (at ``import numba``, and
``scipy.linalg.cython_blas`` when its CPU target starts), so a step that runs a kernel
loads SciPy. Kernels run in every step of the default distance engine
(:class:`~vlink.GeometryModelQuery`: its culls, closed forms and rate rows), in the ``paper``
and ``priority`` laws, in ``hqp``'s default backend ``"daqp"`` (its stack preparation,
:mod:`vlink.solvers.scaling_kernels`, its certificate,
:mod:`vlink.solvers.daqp_certificate`, and its report of the answer, :mod:`vlink.solvers.report_kernels`),
in ``hqp``'s assembly of a stack of built-in tasks (:mod:`vlink.tasks.assembly_kernels`), in the
closed-form laws' joint-limit check and in every controller's velocity limits
(:mod:`vlink.control.joint_box`); the ProxSuite cascade's solve runs none. The ``priority`` recursion and the certificate
decompose inside their kernels (numba's ``np.linalg``); ``paper`` keeps its one SVD in numpy
between two kernels. Products are written as loops (numba's ``@`` takes BLAS). A loop adds
in its own order: where a product feeds DAQP or the certificate it stays numpy's (a loop
there moved DAQP's second answer by 1e-11 and flipped borderline verdicts).

Settings, the same for every kernel:

- ``cache=True``: compiled once per machine and kept beside the module (or in numba's
  user cache when the package is read-only); a new process loads it in milliseconds.
- ``error_model="numpy"``: a division by zero gives inf or nan as numpy's does, not
  a Python exception (the kernels' callers check what they need: finite answers).
- no ``fastmath``: IEEE arithmetic, the operations in the order written.

numba is imported by the modules that define kernels, and those are imported by the
code that first runs one, so ``import vlink`` and ``vlink --help`` never pay for it. A
kernel's user (a solver, a distance engine, a controller) compiles it when it is made (a
``warm_up()``, with the argument types a step passes): numba compiles one version
per type (a read-only array is another type than a writable one), and a control step
should never compile (a cold compile takes seconds; numba's cache keeps it for every later
process). ``NUMBA_DISABLE_JIT=1`` runs the
same kernels as plain Python (slow, for debugging).

A kernel returning arrays runs a little Python as it hands them back (numba unpickles
``numpy.ndarray`` to box them), and a signal handler may run there: Ctrl-C's
``KeyboardInterrupt`` then reaches the caller as a ``SystemError`` ("returned a result
with an exception set") whose cause it is. The Python functions that call kernels are
:func:`interruptible`: they give the caller the exception itself, as an interrupted
Python function would (a run stopped by Ctrl-C keeps its log: tests/faults).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])


def kernel(function: F) -> F:
    """``function`` compiled by numba with the settings above (lazily, at its first call)."""
    import numba

    # numba's Dispatcher is called as the function is (and keeps it as .py_func): typed as it.
    return cast(F, numba.njit(cache=True, error_model="numpy", nogil=True)(function))


def interruptible(function: F) -> F:
    """``function`` (Python that calls kernels) re-raising what a signal handler raised inside a
    kernel's call as itself, not as numba's ``SystemError`` around it (module docstring)."""

    @functools.wraps(function)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return function(*args, **kwargs)
        except SystemError as error:
            # numba's SystemError, around one of its own when the handler ran in its unpickling.
            cause: BaseException = error
            while isinstance(cause, SystemError) and "exception set" in str(cause) and cause.__cause__ is not None:
                cause = cause.__cause__
            if cause is error:
                raise
            raise cause from None

    return cast(F, call)
