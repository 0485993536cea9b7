r"""What every task gives a solver: an equality :math:`J \dot\Phi = \dot x` or an
inequality :math:`C \dot\Phi \le d`, over the extended coordinates.

A task knows nothing of its priority: the :class:`~vlink.tasks.TaskStack` orders
tasks, and the same task serves the ``paper``, ``priority`` and ``hqp`` solvers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vlink.exceptions import InvalidInput, ModelMismatch
from vlink.model.state import State
from vlink.model.virtual_link import Chain


class Equality(NamedTuple):
    r"""Rows :math:`J \dot\Phi = \dot x`; ``J`` of shape (m, nv), ``xdot`` (m,).

    ``activation``: per row :math:`h \in [0, 1]`, shape (m,), carried into
    :attr:`vlink.Level.activation` by the stack for continuous transitions under
    ``priority``; ``None`` (default): every row fully active.
    """

    J: np.ndarray
    xdot: np.ndarray
    activation: np.ndarray | None = None

    @property
    def inactive(self) -> bool:
        """True when the task has no row at this step."""
        return self.J.shape[0] == 0


class Inequality(NamedTuple):
    r"""Rows :math:`C \dot\Phi \le d`; ``C`` of shape (p, nv), ``d`` (p,)."""

    C: np.ndarray
    d: np.ndarray

    @property
    def inactive(self) -> bool:
        """True when the task has no row at this step."""
        return self.C.shape[0] == 0


class Task:
    """Base class of tasks over a chain's extended coordinates.

    Subclasses implement :meth:`compute_equality` and/or :meth:`compute_inequality`
    (returning ``None`` when they have no such part) and say which they give by
    ``gives_equality`` / ``gives_inequality``. Tasks with an error to drive to zero
    also offer ``compute_error(state)`` and ``compute_jacobian(state)``, with these
    signatures in every task (Pink's and mink's contract), so the error of any task is
    read the same way. Priority belongs to the stack, not to the task.

    Args:
        chain: The chain the task is built for; solving it on a state of another
            chain is a :class:`~vlink.ModelMismatch`.
        name: Label used in stacks and results.
    """

    gives_equality = True
    gives_inequality = False

    def __init__(self, chain: Chain, name: str) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain (vlink.attach_virtual_link)")
        self.chain = chain
        self.name = name

    def check_state(self, state: State) -> None:
        """Raise :class:`~vlink.ModelMismatch` if ``state`` is not of this task's chain."""
        if state.chain is not self.chain and state.model is not self.chain.model:
            raise ModelMismatch(
                f"task {self.name!r} was built for {self.chain!r} but the state is of {state.chain!r}"
            )

    def compute_equality(self, state: State) -> Equality | None:
        r"""Rows :math:`J \dot\Phi = \dot x` at ``state``; ``None`` if the task has none."""
        return None

    def compute_inequality(self, state: State, dt: float) -> Inequality | None:
        r"""Rows :math:`C \dot\Phi \le d` at ``state`` for a step of ``dt`` [s]; ``None`` if none."""
        return None

    def joint_space_motion(self, state: State) -> np.ndarray:
        r"""The task as one joint-space motion :math:`J^T \dot x` (nv,), as the ``paper`` law's eqs. (12) and
        (20) take it: defined for tasks whose rows are rows of the identity (zeros without rows).

        Tasks whose Jacobian is a selection by construction (virtual coordinates, posture, joint
        limits, the eq. (6) force) give it directly, without forming the rows; this default forms
        them and checks that they are a selection.

        Raises:
            InvalidInput: a task with a general Jacobian (the paper's eqs. 12 and 20 take
                joint-space motions only).
        """
        equality = self.compute_equality(state)
        if equality is None or equality.inactive:
            return np.zeros(state.nv)
        return selection_motion(self.name, equality.J, equality.xdot)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


def rows_overridden(task: Task, base: type[Task]) -> bool:
    """Whether ``task``'s class forms its rows otherwise than ``base`` does (a subclass's own
    ``compute_equality`` or ``compute_jacobian``): then a shortcut of ``base`` that skips the rows
    (e.g. :meth:`Task.joint_space_motion`'s) does not apply to it."""
    key = (type(task), base)
    found = _OVERRIDDEN.get(key)
    if found is None:  # once per class and base: a class's methods are fixed once it is made
        cls = type(task)
        found = _OVERRIDDEN[key] = (
            getattr(cls, "compute_equality", None) is not getattr(base, "compute_equality", None)
            or getattr(cls, "compute_jacobian", None) is not getattr(base, "compute_jacobian", None))
    return found


_OVERRIDDEN: dict[tuple[type, type], bool] = {}  # rows_overridden's answers


def selection_motion(name: str, J: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    r""":math:`J^T \dot x` for rows ``J`` of the identity (a joint-space motion); task ``name``'s
    other rows are refused with :class:`~vlink.InvalidInput`."""
    # Rows of the identity: as many non-zero entries as rows, and each row summing to 1 (so
    # each has exactly one non-zero, and it is 1); two passes over J instead of five.
    is_selection = np.count_nonzero(J) == J.shape[0] and bool(np.all(J.sum(axis=1) == 1.0))
    if not is_selection:
        raise InvalidInput(
            f"task {name!r}", "a task with a general Jacobian", "joint-space motions for method 'paper' (eqs. 12, 20)"
        )
    return J.T @ xdot


def empty_equality(nv: int) -> Equality:
    """An equality with no rows."""
    return Equality(np.zeros((0, nv)), np.zeros(0))


def empty_inequality(nv: int) -> Inequality:
    """An inequality with no rows."""
    return Inequality(np.zeros((0, nv)), np.zeros(0))
