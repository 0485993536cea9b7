r"""Priority levels in: the :class:`Level`, the plain type every solver takes, and its helpers.

A :class:`Level` is one priority level of a stack, with equalities
:math:`A x = b` and/or inequalities :math:`C x \le d` over the same variables
:math:`x` (for vlink, the extended velocity :math:`\dot\Phi`, docs/design.md section 2).
What a solver returns, the :class:`Solution` with one :class:`LevelResult` per level and a
:class:`Status`, is in :mod:`vlink.solvers.solution`; it is re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.solvers.solution import LevelResult, Solution, Status
from vlink.validation import as_matrix, as_vector

__all__ = [
    "ACTIVE_TOL",
    "Level",
    "LevelResult",
    "Solution",
    "StackedLevels",
    "Status",
    "check_levels",
    "empty_part",
    "fully_active",
    "identity_rows",
    "shared_ones",
    "stacked_levels",
]

# Rows of C x <= d with C x - d above -ACTIVE_TOL count as active (at or past the bound).
ACTIVE_TOL = 1e-7


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _shared(array: np.ndarray) -> np.ndarray:
    """A read-only view of a read-only ``array``, for one array many levels share: numpy refuses to
    make a view of a read-only base writable again, so no holder can change what the others see."""
    return _read_only(array)[...]


@dataclass(frozen=True, eq=False)
class Level:
    r"""One priority level: equalities :math:`A x = b` and/or inequalities :math:`C x \le d`.

    Equalities are met in the least-squares sense, inequalities through slacks
    :math:`C x \le d + w` with :math:`\|w\|^2` minimized (docs/design.md section 3).
    The arrays are copied and made read-only.

    Args:
        A: Equality matrix, shape ``(m, n)`` (a 1-D array is one row).
        b: Equality right-hand side, shape ``(m,)``; required with ``A``.
        C: Inequality matrix, shape ``(p, n)`` (a 1-D array is one row).
        d: Inequality right-hand side, shape ``(p,)``; required with ``C``.
        name: Optional label, used in results and error messages.
        activation: Per equality row activation :math:`h_i \in [0, 1]`, shape ``(m,)``
            (default ``None``: all ones, every row fully active). The ``priority``
            method blends rows in and out with it (Mansard, Remazeilles & Chaumette
            2009, see :mod:`vlink.solvers.priority`): :math:`h_i = 0` is exactly the
            level without row :math:`i`, :math:`h_i = 1` the plain row, and the
            command is continuous in between. The ``hqp`` method does not read it:
            there every row is fully active (so ``hqp`` equals ``priority`` on
            equality stacks whose activations are all ones). Stored as a read-only
            array of ``m`` numbers.

    Raises:
        InvalidInput: a matrix without its right-hand side (or the reverse), a level
            with neither part, shapes that disagree, NaN/inf anywhere, or an
            activation outside [0, 1] or not one per equality row.
    """

    # Array-like or None in; always a read-only float array after __post_init__ (an
    # empty one for a missing part), which is what the annotations say of every read.
    A: np.ndarray = None  # type: ignore[assignment]
    b: np.ndarray = None  # type: ignore[assignment]
    C: np.ndarray = None  # type: ignore[assignment]
    d: np.ndarray = None  # type: ignore[assignment]
    name: str = ""
    activation: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        label = f"Level {self.name!r}" if self.name else "Level"
        if not isinstance(self.name, str):
            raise InvalidInput(f"{label}.name", self.name, "a string")
        if self.A is None and self.C is None:
            raise InvalidInput(f"{label}.A/C", None, "at least one of A (with b) or C (with d)")
        n = None
        parts: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for mat_name, vec_name in (("A", "b"), ("C", "d")):
            mat, vec = getattr(self, mat_name), getattr(self, vec_name)
            if mat is None and vec is None:
                continue
            if mat is None or vec is None:
                missing = mat_name if mat is None else vec_name
                raise InvalidInput(f"{label}.{missing}", None, f"an array: {mat_name} and {vec_name} go together")
            matrix = np.asarray(mat, dtype=float) if _is_numeric(mat) else mat
            if isinstance(matrix, np.ndarray) and matrix.ndim == 1:
                matrix = matrix.reshape(1, -1)
            matrix = as_matrix(f"{label}.{mat_name}", matrix)
            vector = as_vector(f"{label}.{vec_name}", vec, matrix.shape[0])
            if n is not None and matrix.shape[1] != n:
                raise InvalidInput(
                    f"{label}.{mat_name}",
                    f"array of shape {matrix.shape}",
                    f"{n} columns, as many as A has",
                )
            n = matrix.shape[1]
            parts[mat_name] = (matrix, vector)
        for mat_name, vec_name in (("A", "b"), ("C", "d")):
            matrix, vector = parts.get(mat_name, (np.zeros((0, n or 0)), np.zeros(0)))
            object.__setattr__(self, mat_name, _read_only(matrix))
            object.__setattr__(self, vec_name, _read_only(vector))
        object.__setattr__(self, "activation", _checked_activation(label, self.activation, self.A.shape[0]))

    @classmethod
    def from_trusted(
        cls,
        A: np.ndarray,
        b: np.ndarray,
        C: np.ndarray | None = None,
        d: np.ndarray | None = None,
        name: str = "",
        activation: np.ndarray | None = None,
    ) -> Level:
        """A level from arrays the caller built itself (fresh, not shared with anyone).

        For a task stack's per-step assembly, a hot path of every control step: the arrays are taken as they are (made
        read-only, not copied) when they are 2-D/1-D float arrays of agreeing shapes
        and finite; anything else goes through the checked constructor, which raises
        the same errors as ``Level(...)``. One sum per array tests finiteness: a NaN
        or inf makes it non-finite (an overflow to inf only sends finite input to the
        checked path, which accepts it). ``activation`` always goes through the
        check (``None``: all ones).
        """
        if C is None or d is None:
            C, d = _empty_like_rows(A), _EMPTY_VECTOR
        if (
            type(A) is np.ndarray and type(b) is np.ndarray and type(C) is np.ndarray and type(d) is np.ndarray
            and A.dtype == _FLOAT and b.dtype == _FLOAT and C.dtype == _FLOAT and d.dtype == _FLOAT
            and A.ndim == 2 and C.ndim == 2 and b.shape == (A.shape[0],) and d.shape == (C.shape[0],)
            and A.shape[1] == C.shape[1]
            and isinstance(name, str)
            and math.isfinite(float(A.sum()) + float(b.sum()))
            and (C.size == 0 or math.isfinite(float(C.sum()) + float(d.sum())))  # an empty part sums to 0
        ):
            level = object.__new__(cls)
            for key, value in (("A", A), ("b", b), ("C", C), ("d", d)):
                if value.flags.writeable:
                    value.setflags(write=False)
                object.__setattr__(level, key, value)
            object.__setattr__(level, "name", name)
            object.__setattr__(level, "activation", _checked_activation(name, activation, A.shape[0], named=False))
            return level
        if C.shape[0] == 0 and d.shape == (0,):
            return cls(A=A, b=b, name=name, activation=activation)  # type: ignore[arg-type]  # None: all ones
        return cls(A=A, b=b, C=C, d=d, name=name, activation=activation)  # type: ignore[arg-type]  # None: all ones

    @classmethod
    def from_verified(cls, A: np.ndarray, b: np.ndarray, C: np.ndarray, d: np.ndarray, name: str,
                      activation: np.ndarray | None) -> Level:
        """A level from read-only float arrays the caller has verified itself: agreeing shapes
        (``A`` (m, n), ``b`` (m,), ``C`` (p, n), ``d`` (p,)), every entry finite, ``activation``
        (m,) in [0, 1] or ``None`` (all ones). Nothing is checked or copied: the task stack's
        assembly verifies a whole step's rows at once and hands each level views of them
        (:meth:`vlink.TaskStack.build`); anyone else wants :meth:`from_trusted` or ``Level(...)``.
        """
        level = object.__new__(cls)
        # The instance dict in one update: what six object.__setattr__ calls store (the fields
        # of a frozen dataclass without slots live there), at half the cost (every level of every step).
        level.__dict__.update(A=A, b=b, C=C, d=d, name=name,
                              activation=shared_ones(A.shape[0]) if activation is None else activation)
        return level

    def rescaled(self, matrix_power: int, rhs_power: int) -> Level:
        r"""This level with ``A, C`` times :math:`2^{matrix\_power}` and ``b, d`` times :math:`2^{rhs\_power}` (exact).

        Name and activation are shared (both read-only, checked once already): the
        hqp's scale normalization (:mod:`vlink.solvers.scaling`) builds one per level
        every solve. A product that leaves the doubles goes through the checked
        constructor, which raises what ``Level(...)`` raises.
        """
        # Floating-point warnings follow the caller's np.errstate (one around a whole
        # stack: vlink.solvers.scaling.normalized_levels). Only a positive power can
        # overflow (a negative one at most underflows, to a finite number), so only then
        # is the product tested.
        # A power 0 leaves an array as it is (exactly): the read-only array itself is shared.
        A = np.ldexp(self.A, matrix_power) if matrix_power else self.A
        b = np.ldexp(self.b, rhs_power) if rhs_power else self.b
        if self.n_in:
            C = np.ldexp(self.C, matrix_power) if matrix_power else self.C
            d = np.ldexp(self.d, rhs_power) if rhs_power else self.d
        else:
            C, d = self.C, self.d
        if (matrix_power > 0 and not math.isfinite(float(A.sum()) + float(C.sum()))) or (
                rhs_power > 0 and not math.isfinite(float(b.sum()) + float(d.sum()))):
            # Overflow (or a finite sum that overflows: the checked path accepts that).
            return Level.from_trusted(A, b, C, d, name=self.name, activation=np.array(self.activation))
        level = object.__new__(Level)
        for key, value in (("A", A), ("b", b), ("C", C), ("d", d)):
            if value.flags.writeable:
                value.setflags(write=False)
            object.__setattr__(level, key, value)
        object.__setattr__(level, "name", self.name)
        object.__setattr__(level, "activation", self.activation)
        return level

    @property
    def n(self) -> int:
        """Number of variables (columns)."""
        return int(self.A.shape[1])  # type: ignore[union-attr]

    @property
    def n_eq(self) -> int:
        """Number of equality rows."""
        return int(self.A.shape[0])  # type: ignore[union-attr]

    @property
    def fully_active(self) -> bool:
        """True when every equality row has activation 1 (the plain level)."""
        return bool(np.all(self.activation == 1.0))

    @property
    def n_in(self) -> int:
        """Number of inequality rows."""
        return int(self.C.shape[0])  # type: ignore[union-attr]

    def equality_residual(self, x: np.ndarray) -> float:
        r""":math:`\|A x - b\|_2` (0 without equalities)."""
        return float(np.linalg.norm(self.A @ x - self.b))  # type: ignore[operator]

    def inequality_violation(self, x: np.ndarray) -> float:
        r""":math:`\|\max(0, C x - d)\|_2` (0 without inequalities)."""
        return float(np.linalg.norm(np.maximum(self.C @ x - self.d, 0.0)))  # type: ignore[operator]

    def active_set(self, x: np.ndarray, tol: float = ACTIVE_TOL) -> np.ndarray:
        r"""Indices of the inequality rows at or past their bound: :math:`C_i x - d_i \ge -tol`."""
        return np.flatnonzero(self.C @ x - self.d >= -tol)  # type: ignore[operator]


_FLOAT = np.dtype(float)
_EMPTY_VECTOR = _shared(np.zeros(0))


def _checked_activation(label: str, activation: Any, rows: int, named: bool = True) -> np.ndarray:
    """``activation`` as a read-only array of ``rows`` numbers in [0, 1] (``None``: ones).

    ``label`` is the level's label for errors, or with ``named=False`` its bare name
    (the label is then only made when there is an error to raise: the trusted
    constructor runs every control step).
    """
    if activation is None:
        return shared_ones(rows)
    if not named:
        label = f"Level {label!r}" if label else "Level"
    if type(activation) is np.ndarray and activation.dtype == _FLOAT and activation.shape == (rows,):
        # The common case (a task stack's own float vector), checked with two
        # reductions instead of three passes: a NaN makes min/max NaN, failing both
        # comparisons, so the accepted values are exactly the finite ones in [0, 1].
        copied = activation.copy()
        if rows and not (copied.min() >= 0.0 and copied.max() <= 1.0):
            raise InvalidInput(f"{label}.activation", activation, "finite numbers in [0, 1]")
        return _read_only(copied)
    try:
        values = np.array(activation, dtype=float).reshape(-1) if np.ndim(activation) <= 1 else None
    except (TypeError, ValueError):
        values = None
    if values is None or values.shape != (rows,):
        raise InvalidInput(f"{label}.activation", activation, f"{rows} numbers in [0, 1], one per equality row")
    if not (np.all(np.isfinite(values)) and np.all(values >= 0.0) and np.all(values <= 1.0)):
        raise InvalidInput(f"{label}.activation", activation, "finite numbers in [0, 1]")
    return _read_only(values)


def shared_ones(rows: int) -> np.ndarray:
    """A read-only vector of ``rows`` ones, one per row count, shared (it cannot be changed): the
    activation of a level without activations."""
    ones = _ONES.get(rows)
    if ones is None:
        ones = _ONES[rows] = _shared(np.ones(rows))
    return ones


def fully_active(activation: np.ndarray) -> bool:
    """Whether a level's ``activation`` (checked: in [0, 1]) is all ones: the shared vector of ones a
    level without activations holds (an identity test), or a least value of 1."""
    return activation.size == 0 or activation is _ONES.get(activation.size) or activation.min() == 1.0


def _empty_like_rows(A: np.ndarray) -> np.ndarray:
    """A read-only (0, n) matrix with as many columns as ``A`` (:func:`empty_part`'s)."""
    return empty_part(A.shape[1] if isinstance(A, np.ndarray) and A.ndim == 2 else 0)[0]


class StackedLevels(list):  # type: ignore[type-arg]  # a list of Level
    """A step's levels (a ``list`` of :class:`Level`) that knows the one stacked array they are views of.

    :func:`stacked_levels` makes it: ``rows`` and ``rhs`` (read-only) hold every equality row, then every
    inequality row, and ``counts`` each level's ``(m, p)``. hqp's prepare stacks a list's levels again
    (each level's ``A``, then its ``C``); from these it takes the rows in that order in one gather, and
    skips the levels' checks, while :meth:`stacked` says the list still holds the levels it was made
    with (a list may be changed: then it is a list like any other).
    """

    def __init__(self, levels: list[Level], rows: np.ndarray, rhs: np.ndarray,
                 counts: tuple[tuple[int, int], ...]) -> None:
        super().__init__(levels)
        self.rows, self.rhs, self.counts = rows, rhs, counts
        self._made = tuple(levels)

    def stacked(self) -> tuple[np.ndarray, np.ndarray, tuple[tuple[int, int], ...]] | None:
        """``(rows, rhs, counts)`` while the list holds the levels it was made with, else ``None``."""
        made = self._made
        if len(self) != len(made) or any(level is not original for level, original in zip(self, made)):
            return None
        return self.rows, self.rhs, self.counts


def stacked_levels(rows: np.ndarray, rhs: np.ndarray, equalities: int, names: Sequence[str],
                   sizes: Sequence[tuple[int, int, bool]], activation: np.ndarray | None = None) -> StackedLevels:
    """One step's levels as views of its stacked rows: ``rows`` and ``rhs`` read-only, every equality row
    (the first ``equalities``) then every inequality row, in stack order; per level ``(m, p, weighted)`` in
    ``sizes``, its activation a view of ``activation`` (the equality rows') when ``weighted``, else the
    shared ones. The caller has verified the rows (:meth:`Level.from_verified`)."""
    A, b, C, d = rows[:equalities], rhs[:equalities], rows[equalities:], rhs[equalities:]
    built, counts = [], []
    row = column = 0
    for name, (m, p, weighted) in zip(names, sizes):
        h = activation[row:row + m] if weighted and activation is not None else None  # None: the shared ones
        built.append(Level.from_verified(A[row:row + m], b[row:row + m], C[column:column + p], d[column:column + p],
                                         name, h))
        counts.append((m, p))
        row, column = row + m, column + p
    return StackedLevels(built, rows, rhs, tuple(counts))


def empty_part(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A level's absent part over ``n`` variables: a (0, n) matrix and a (0,) vector, read-only
    and shared (one per ``n``: they are empty and read-only, so no level can change them)."""
    empty = _EMPTY_ROWS.get(n)
    if empty is None:
        empty = _EMPTY_ROWS[n] = _shared(np.zeros((0, n)))
    return empty, _EMPTY_VECTOR


def identity_rows(n: int) -> np.ndarray:
    """The n x n identity, read-only and shared (one per ``n``), for what every step would otherwise
    allocate anew: the ``paper`` law's joint-space levels (eqs. 12, 20), hqp's bound rows and first
    basis, DAQP's minimum-norm rows."""
    identity = _IDENTITIES.get(n)
    if identity is None:
        identity = _IDENTITIES[n] = _shared(np.eye(n))
    return identity


_EMPTY_ROWS: dict[int, np.ndarray] = {}
_ONES: dict[int, np.ndarray] = {}
_IDENTITIES: dict[int, np.ndarray] = {}


def _is_numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True



def check_levels(levels: Sequence[Level], n: int | None) -> int:
    """Check that ``levels`` are :class:`Level` objects of one size; return that size."""
    # A list first: the Sequence ABC's isinstance costs a microsecond, every solve.
    if type(levels) is not list and (isinstance(levels, Level) or not isinstance(levels, Sequence)):
        raise InvalidInput("levels", type(levels).__name__, "a list of vlink.Level, highest priority first")
    sizes = set()
    for k, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InvalidInput(f"levels[{k}]", type(level).__name__, "a vlink.Level")
        sizes.add(level.A.shape[1])  # level.n without the property (every solve, every level)
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InvalidInput("n", n, "a non-negative integer")
        sizes.add(int(n))
    if not sizes:
        raise InvalidInput("n", None, "the number of variables (n=...), needed for an empty stack")
    if len(sizes) > 1:
        shown = {k: level.n for k, level in enumerate(levels)}
        raise InvalidInput("levels", f"column counts {shown}" + ("" if n is None else f" and n={n}"), "one size")
    return sizes.pop()
