"""vlink.compiled: a signal during a kernel's call reaches the caller as what its handler raised.

numba runs a little Python while it returns a kernel's arrays; a handler that raises there
(Ctrl-C's KeyboardInterrupt) would surface as a SystemError, and a run stopped by Ctrl-C
would not be one (tests/faults/test_nothing_lost.py). The storm below sends SIGALRM every
50 us while the laws' compiled paths run, many times over: every interruption must be the
handler's own exception.
"""

from __future__ import annotations

import functools
import gc
import signal

import numpy as np
import pytest

import vlink
from vlink.solvers.paper import paper_law
from vlink.solvers.priority import recursive_priority
from vlink.solvers.priority_kernels import compiled_recursion


class Stop(Exception):
    """What the test's handler raises."""


def _raise(signum, frame):
    raise Stop


@functools.cache
def _certificate():
    """The certificate of hqp's DAQP backend on a stack that takes its whole path (verdict SIGNED:
    the kernel that hands back arrays, then the numpy search), on its optimum y = 0."""
    from vlink.solvers.daqp_hierarchy import certified
    from vlink.solvers.hqp import HierarchicalQP

    levels = [vlink.Level(C=np.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]]), d=np.zeros(3)),
              vlink.Level(A=np.eye(2), b=np.array([1.0, -1.0]))]
    prepared = HierarchicalQP().prepare(levels)
    y = np.zeros(2)
    assert certified(prepared, y)
    return lambda: certified(prepared, y)


@functools.cache
def _prepare():
    """hqp's compiled stack preparation (backend "daqp", vlink.solvers.scaling_kernels) on a stack it normalizes."""
    from vlink.solvers.daqp_hierarchy import DaqpHierarchicalQP

    cascade = DaqpHierarchicalQP().cascade
    levels = [vlink.Level(A=np.eye(2) * 1e3, b=np.ones(2)), vlink.Level(C=np.ones((1, 2)), d=np.zeros(1))]
    bounds = (np.full(2, -1.0), np.full(2, 1.0))
    assert cascade.prepare(levels, bounds=bounds).rows is not None
    return lambda: cascade.prepare(levels, bounds=bounds)


STACK = [(np.eye(3, 7), np.ones(3)), (np.ones((2, 7)), np.ones(2))]
CALLS = {
    "priority": lambda: compiled_recursion(STACK, 7, 0.1, 0.5, 1e-9, [None, np.array([0.5, 1.0])]),
    "paper": lambda: paper_law(np.eye(3, 7), np.ones(3), np.ones(7), np.ones(7), damping=0.1),
    # The recorded law takes the per-level kernels.
    "priority levels": lambda: recursive_priority(STACK, activations=[None, np.array([0.5, 1.0])]),
    "hqp certificate": lambda: _certificate()(),  # the stack prepared once, at the first call
    "hqp prepare": lambda: _prepare()(),
}


def _distances():
    """The compiled distance engine's update on samm-visibility's first state (closed forms and culls)."""
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build

    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.05), "hqp")
    built.simulation.step(0)
    engine = built.controller.state.distances
    q = built.controller.state.q.copy()  # the extended chain's q of that step
    engine.update(q)
    assert engine.proximities  # the state has close pairs: the closed forms run
    return lambda: (engine.update(q + 1e-9), engine.update(q))  # a new placement each call


CALLS["distances"] = _distances


@pytest.mark.parametrize("name", sorted(CALLS))
def test_an_interrupted_kernel_call_raises_the_handler_s_exception(name):
    call = CALLS[name]() if name == "distances" else CALLS[name]
    call()  # compiled (or loaded) before the storm
    previous = signal.signal(signal.SIGALRM, _raise)
    caught = []
    gc.disable()  # a collection's callbacks (hypothesis has one) would take some of the signals, unraisably
    try:
        for _ in range(300):
            try:
                signal.setitimer(signal.ITIMER_REAL, 5e-5)
                for _ in range(10_000):
                    call()
            except BaseException as error:  # noqa: BLE001 - the type is what is checked
                caught.append(type(error))
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0.0)
    finally:
        signal.signal(signal.SIGALRM, previous)
        gc.enable()
    assert caught and set(caught) == {Stop}, {kind.__name__: caught.count(kind) for kind in set(caught)}
