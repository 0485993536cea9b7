r"""Scale-free solving: each level normalized by its own size, the variables by theirs.

Every tolerance of the solvers (rank thresholds, active-set and feasibility tests,
the QP backend's stopping rule) is meant for numbers of order one. A level is a
set of equations, so it can be rescaled without changing what it asks:

.. math::

    \arg\min_{x,w} \|A x - b\|^2 + \|w\|^2 \ \text{s.t.}\ C x \le d + w
    \;=\; \arg\min_{x,w} \|\tfrac{A}{s} x - \tfrac{b}{s}\|^2 + \|w\|^2
    \ \text{s.t.}\ \tfrac{C}{s} x \le \tfrac{d}{s} + w

for any :math:`s > 0` (the objective is only multiplied by :math:`1/s^2`, the
feasible set and the optimal slacks by nothing and :math:`1/s`), and so can the
variables: with :math:`x = t y`, :math:`A x = b` is :math:`A y = b / t`, bounds
become :math:`l / t \le y \le u / t` and :math:`x^T W^{-1} x = t^2\, y^T W^{-1} y`
has the same minimizer. So the solvers work on

.. math::

    A' = A / s_k,\quad b' = b / (s_k t),\quad C' = C / s_k,\quad d' = d / (s_k t),
    \quad y = x / t,

with :math:`s_k` the largest entry of the level's matrices and :math:`t` the size the
levels ask of :math:`x` (:func:`variable_exponent`); then :math:`x = t y`. Both
factors are powers of two, so the scaling is exact in floating point (no rounding,
only over- or underflow at the ends of the range), and a level whose largest entry
is in [1, 2) is not touched at all. A Gaussian-force level of entries around 1e-200
far from obstacles is thus solved as a level of entries around 1: nothing is
refused for being small or large, and every test on normalized quantities is
relative to the data's own scale.

Only what cannot be represented is refused: an answer :math:`x = t y` beyond the
largest double (:class:`~vlink.InvalidInput` naming the levels).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.solvers.levels import Level
from vlink.validation import all_finite

# Largest |exponent| of 2 a double can scale by and stay normal (2^1023 is the
# largest power of two; 2^-1022 the smallest normal one).
MAX_EXPONENT = 1023


def exponent(value: float) -> int:
    r"""The :math:`e` with :math:`2^e \le |value| < 2^{e+1}` (0 for 0, inf or NaN).

    Dividing by :math:`2^e` brings ``value`` into [1, 2), exactly.
    """
    if value == 0.0 or not math.isfinite(value):
        return 0
    return math.frexp(value)[1] - 1


def largest(array: np.ndarray) -> float:
    """The largest absolute entry (0 for an empty array)."""
    # The ndarray method, not np.max: the same reduction without numpy's dispatch wrapper.
    return float(np.abs(array).max()) if array.size else 0.0


def scaled(array: np.ndarray, power: int) -> np.ndarray:
    r"""``array`` times :math:`2^{power}`, exactly (no rounding); ``power = 0`` returns ``array`` itself."""
    if power == 0:
        return array
    with np.errstate(over="ignore", under="ignore"):  # callers check what must be finite
        return np.ldexp(array, power)


def scaled_number(value: float, power: int) -> float:
    r"""``value`` times :math:`2^{power}` (``inf`` past the largest double, no ``OverflowError``)."""
    if power == 0 or value == 0.0:  # nothing to scale (a zero damping, the common case)
        return value
    with np.errstate(over="ignore", under="ignore"):
        return float(np.ldexp(value, power))


def level_exponent(level: Level) -> int:
    r""":math:`e_k` with :math:`s_k = 2^{e_k}`: the exponent of the largest entry of ``A`` and ``C``.

    The right-hand sides do not count: after division by :math:`s_k` they are in the
    units of :math:`x` (:math:`b / s_k \approx A/s_k\, x`), and :func:`variable_exponent`
    takes them from there. A level whose matrices are zero keeps :math:`e_k = 0`.
    """
    return exponent(max(largest(level.A), largest(level.C)))


def variable_exponent(levels: Sequence[Level], lower: np.ndarray, upper: np.ndarray) -> int:
    r""":math:`e_x` with :math:`t = 2^{e_x}` of the size the stack asks of :math:`x`.

    Each level with a non-zero matrix asks :math:`x` of about :math:`\|b\| / \|A\|` and
    :math:`\|d\| / \|C\|` (largest entries); the largest of these is the scale of the
    answer (a sum is as large as its largest part). Hard bounds cap it: when every
    variable is bounded on both sides, :math:`|x_i| \le \max(|l_i|, |u_i|)`. A stack
    that asks for nothing (every right-hand side zero) gets the bounds' own size if
    they exclude 0, else :math:`t = 1`. Only the order of magnitude matters: it puts
    the normalized problem's numbers near one, where its tolerances are meant.
    """
    return stack_exponents(levels, lower, upper)[1]


def stack_exponents(levels: Sequence[Level], lower: np.ndarray, upper: np.ndarray) -> tuple[list[int], int]:
    """``([level_exponent(level) for level in levels], variable_exponent(levels, lower, upper))``.

    In one pass that takes each array's largest entry once (both exponents read
    them; the hqp asks for both every solve).
    """
    # Every non-empty array's largest |entry| in one reduction over their concatenation
    # (a handful of numpy calls per stack instead of two per array).
    parts: list[np.ndarray] = []
    starts: list[int] = []
    start = 0
    for level in levels:
        for matrix, vector in ((level.A, level.b), (level.C, level.d)):
            if matrix.size:  # the order the loop below reads them in
                for array in (matrix, vector) if vector.size else (matrix,):
                    parts.append(array.reshape(-1))
                    starts.append(start)
                    start += array.size
    tops: list[float] = []
    if parts:
        tops = np.maximum.reduceat(np.abs(np.concatenate(parts)), starts).tolist()
    index = 0
    found: list[list[tuple[float, float]]] = []
    for level in levels:
        own = []
        for matrix, vector in ((level.A, level.b), (level.C, level.d)):
            if not matrix.size:
                continue
            top = tops[index]
            index += 1
            size = 0.0
            if vector.size:
                size = tops[index]
                index += 1
            own.append((top, size))
        found.append(own)
    return exponents_of(found, lower, upper)


def exponents_of(tops: Sequence[Sequence[tuple[float, float]]], lower: np.ndarray,
                 upper: np.ndarray) -> tuple[list[int], int]:
    """:func:`stack_exponents` from the largest entries: per level, ``(largest |matrix entry|, largest
    |right-hand side|)`` of each of its non-empty matrices (``A``, then ``C``)."""
    powers = []
    asked = 0
    found = False
    for own in tops:
        top_level = 0.0
        for top, size in own:
            top_level = max(top_level, top)
            if top > 0.0 and size > 0.0:
                # |b| / |A| as a power of two, without forming a quotient that may overflow.
                candidate = exponent(size) - exponent(top)
                asked = candidate if not found else max(asked, candidate)
                found = True
        powers.append(exponent(top_level))
    if not found:
        # Nothing asked: x is 0 unless the bounds keep it away from 0.
        away = np.maximum(np.where(np.isfinite(lower), lower, 0.0), -np.where(np.isfinite(upper), upper, 0.0))
        distance = float(np.max(away, initial=0.0))
        return powers, exponent(distance) if distance > 0.0 else 0
    if lower.size and all_finite(lower) and all_finite(upper):
        reach = max(largest(lower), largest(upper))
        if reach > 0.0:
            asked = min(asked, exponent(reach))
    return powers, min(max(asked, -MAX_EXPONENT), MAX_EXPONENT)


class NormalizedStack(NamedTuple):
    """:func:`normalized_stack`'s answer.

    Attributes:
        powers: :func:`level_exponent` of each level.
        variable: :func:`variable_exponent` of the stack.
        levels: :func:`normalized_levels` of the levels (the same values, bit for bit).
        rows: Every normalized level's non-empty matrices stacked in priority order (each
            level: ``A``, then ``C``), read-only; the normalized levels' arrays are views of it
            (``None`` when they are not: an empty stack, a stack of no rows or no columns, or
            a product past the largest double).
        rhs: Their right-hand sides (``b``, then ``d``) likewise, or ``None``.
    """

    powers: list[int]
    variable: int
    levels: list[Level]
    rows: np.ndarray | None
    rhs: np.ndarray | None


class _Plan(NamedTuple):
    """What :func:`normalized_stack` needs of a stack's shape (per level ``(m, p)``): kept, a loop's stacks have a few."""

    owner: list[int]  # per non-empty part (each level: A, then C), its level
    row_part: np.ndarray  # per row, its part
    starts: np.ndarray  # per part, its first row
    views: list[tuple[int, int, int]]  # per level: its first row, its first C row, its end
    bounds: np.ndarray  # starts, then the number of rows (int64: vlink.solvers.scaling_kernels)
    owners: np.ndarray  # owner, as int64
    level_rows: np.ndarray  # views, as an int64 array (levels x 3: vlink.solvers.report_kernels)
    counts: tuple[tuple[int, int], ...]  # per level (m, p): the shape this plan is of
    # Where each row of that order is in a StackedLevels' rows (every equality row, then every inequality row).
    gather: np.ndarray


_PLANS: dict[tuple[tuple[int, int], ...], _Plan] = {}
MAX_PLANS = 256


def stack_plan(counts: tuple[tuple[int, int], ...]) -> _Plan:
    """The plan of a stack of levels of ``(m, p)`` rows each (kept: a control loop's stacks have a few shapes)."""
    plan = _PLANS.get(counts)
    if plan is None:
        if len(_PLANS) >= MAX_PLANS:  # a long run of ever new shapes: start over, not grow
            _PLANS.clear()
        owner = [k for k, (m, p) in enumerate(counts) for rows in (m, p) if rows]
        rows = [rows for m, p in counts for rows in (m, p) if rows]
        ends = np.cumsum(rows, dtype=np.intp)
        views = []
        row = 0
        for m, p in counts:
            views.append((row, row + m, row + m + p))
            row += m + p
        starts = ends - np.array(rows, dtype=np.intp)
        equalities = sum(m for m, _ in counts)
        gather, done = [], [0, 0]
        for m, p in counts:
            gather += [*range(done[0], done[0] + m), *range(equalities + done[1], equalities + done[1] + p)]
            done = [done[0] + m, done[1] + p]
        plan = _PLANS[counts] = _Plan(owner, np.repeat(np.arange(len(rows)), rows), starts, views,
                                      np.append(starts, row).astype(np.int64), np.array(owner, dtype=np.int64),
                                      np.array(views, dtype=np.int64).reshape(len(counts), 3), counts,
                                      np.array(gather, dtype=np.intp))
    return plan


def normalized_stack(levels: Sequence[Level], lower: np.ndarray, upper: np.ndarray) -> NormalizedStack:
    r""":func:`stack_exponents` and :func:`normalized_levels` in one pass over one stacked array.

    Every level's rows are stacked once (each level: ``A``, then ``C``); the largest
    entries come from that array's row maxima, and the normalization is one
    ``ldexp`` of it by a per-row power of two (and one of the right-hand sides):
    the same exact products as level by level, so the same values bit for bit. The
    normalized levels are read-only views of it (a level whose powers are both 0 is
    the caller's own object, as :func:`normalized_levels` gives it).
    """
    size = levels[0].n if levels else 0
    matrices, vectors, counts = stacked_parts(levels)
    if not size or not matrices:
        powers, variable = stack_exponents(levels, lower, upper)
        return NormalizedStack(powers, variable, normalized_levels(levels, powers, variable), None, None)
    plan = stack_plan(tuple(counts))
    J = np.concatenate(matrices)
    rhs = np.concatenate(vectors)
    matrix_tops = np.maximum.reduceat(np.abs(J).max(axis=1), plan.starts).tolist()
    vector_tops = np.maximum.reduceat(np.abs(rhs), plan.starts).tolist()
    # exponents_of's rule, on these parts (every entry finite: a non-zero top is a normal
    # or subnormal double, exponent(top) = frexp(top)[1] - 1).
    frexp = math.frexp
    level_tops = [0.0] * len(counts)
    asked: int | None = None
    for k, top, top_rhs in zip(plan.owner, matrix_tops, vector_tops):
        if top > level_tops[k]:
            level_tops[k] = top
        if top > 0.0 and top_rhs > 0.0:
            candidate = frexp(top_rhs)[1] - frexp(top)[1]
            if asked is None or candidate > asked:
                asked = candidate
    powers = [frexp(top)[1] - 1 if top > 0.0 else 0 for top in level_tops]
    if asked is None:
        variable = exponents_of([], lower, upper)[1]  # nothing asked: the bounds' rule
    else:
        if lower.size:
            reach = max(largest(lower), largest(upper))
            if 0.0 < reach < math.inf:  # every bound finite (no NaN in bounds)
                asked = min(asked, exponent(reach))
        variable = min(max(asked, -MAX_EXPONENT), MAX_EXPONENT)
    shifts = [-powers[k] for k in plan.owner]
    if variable or any(shifts):
        row_shift = np.array(shifts, dtype=np.int64)[plan.row_part]
        with np.errstate(over="ignore", under="ignore"):  # callers check what must be finite
            if any(shifts):
                J = np.ldexp(J, row_shift[:, None])
            rhs = np.ldexp(rhs, row_shift - variable)
        if (max(shifts) > 0 or max(shifts) - variable > 0) and not (np.isfinite(J).all() and np.isfinite(rhs).all()):
            # Past the largest double: level by level, as normalized_levels does (and raises).
            return NormalizedStack(powers, variable, normalized_levels(levels, powers, variable), None, None)
    J.setflags(write=False)
    rhs.setflags(write=False)
    return NormalizedStack(powers, variable, normalized_views(levels, powers, variable, J, rhs, plan), J, rhs)


def stacked_parts(levels: Sequence[Level]) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple[int, int]]]:
    """The levels' non-empty parts in stack order (each level: ``A``, then ``C``), their right-hand
    sides, and each level's ``(equality rows, inequality rows)``: what one stacked array is made of."""
    matrices: list[np.ndarray] = []
    vectors: list[np.ndarray] = []
    counts = []
    for level in levels:
        A, C = level.A, level.C
        m, p = A.shape[0], C.shape[0]
        if m:
            matrices.append(A)
            vectors.append(level.b)
        if p:
            matrices.append(C)
            vectors.append(level.d)
        counts.append((m, p))
    return matrices, vectors, counts


def normalized_views(levels: Sequence[Level], powers: Sequence[int], variable: int, J: np.ndarray, rhs: np.ndarray,
                     plan: _Plan) -> list[Level]:
    """The normalized levels as read-only views of the stacked, normalized ``J`` and ``rhs`` (a level
    whose powers are both 0 is the caller's own object, as :func:`normalized_levels` gives it)."""
    verified = Level.from_verified
    return [level if power == 0 and variable == 0 else
            verified(J[row:middle], rhs[row:middle], J[middle:end], rhs[middle:end], level.name, level.activation)
            for level, power, (row, middle, end) in zip(levels, powers, plan.views)]


class NormalizedViews(Sequence[Level]):
    """:func:`normalized_views` of a stack, made when first read (then kept), optionally followed by one
    more level (the minimum norm of :attr:`~vlink.solvers.hqp.PreparedStack.stack`).

    hqp's fast path (backend ``"daqp"``) reads the stacked rows, not the levels: a step whose
    caller reads only the command makes none of these views (issue 15). A second sequence made
    with :meth:`followed_by` shares the first's views.
    """

    __slots__ = ("_arguments", "_base", "_last", "_made")

    def __init__(self, levels: Sequence[Level], powers: Sequence[int], variable: int, J: np.ndarray,
                 rhs: np.ndarray, plan: _Plan) -> None:
        self._arguments = (levels, powers, variable, J, rhs, plan)
        self._base: NormalizedViews | None = None
        self._last: Level | None = None
        self._made: list[Level] | None = None

    def followed_by(self, last: Level) -> NormalizedViews:
        """These levels, then ``last``."""
        joined = NormalizedViews(*self._arguments)
        joined._base, joined._last = self, last
        return joined

    def _views(self) -> list[Level]:
        made = self._made
        if made is None:
            if self._base is not None and self._last is not None:
                made = [*self._base._views(), self._last]
            else:
                made = normalized_views(*self._arguments)
            self._made = made
        return made

    def __len__(self) -> int:
        return len(self._arguments[0]) + (self._last is not None)

    def __getitem__(self, index):  # type: ignore[no-untyped-def, override]  # Sequence's int and slice forms
        return self._views()[index]

    def __iter__(self) -> Iterator[Level]:
        return iter(self._views())

    def __repr__(self) -> str:
        return f"NormalizedViews({self._views()!r})"


def normalized_level(level: Level, power: int, variable: int) -> Level:
    r"""``level`` divided by :math:`s_k = 2^{power}`, its right-hand sides also by :math:`t = 2^{variable}`.

    The same level (unchanged object) when both are 0, the common case at normal
    scale. Names and activations are kept.
    """
    return normalized_levels([level], [power], variable)[0]


def normalized_levels(levels: Sequence[Level], powers: Sequence[int], variable: int) -> list[Level]:
    """:func:`normalized_level` of each level, under one ``errstate`` (callers check what must be finite)."""
    with np.errstate(over="ignore", under="ignore"):
        return [level if power == 0 and variable == 0 else level.rescaled(-power, -power - variable)
                for level, power in zip(levels, powers)]


def beyond_the_doubles(what: str, detail: str) -> InvalidInput:
    """The typed error of data whose answer (or a right-hand side in the units of x) is no double."""
    return InvalidInput(what, detail, "levels whose answer is representable: |x| below 1.8e308 (the largest double)")


def unscaled_answer(y: np.ndarray, variable: int, what: str = "levels") -> np.ndarray:
    r""":math:`x = 2^{variable}\, y`, or an :class:`~vlink.InvalidInput` when that overflows.

    An answer beyond the largest double cannot be represented: the data asks for
    it (e.g. :math:`A \approx 10^{-300}`, :math:`b \approx 10^{10}`), so the error names
    the levels. Underflow is not an error: the nearest double of a tiny answer is it.
    """
    x = scaled(y, variable)
    if not all_finite(x):
        raise beyond_the_doubles(what, f"data whose answer has |x| of about 2^{variable + exponent(largest(y[np.isfinite(y)]))}")
    return x


def norm(vector: np.ndarray) -> float:
    r""":math:`\|v\|_2` that neither over- nor underflows where the norm itself does not.

    ``numpy.linalg.norm`` of a vector is :math:`\sqrt{v \cdot v}`: inf past entries of
    ~1e154, 0 below ~1e-162. Divided first by the power of two of its largest entry
    (exact), the sum of squares is near 1; unchanged for entries in [1, 2).
    """
    power = exponent(largest(vector))
    return scaled_number(float(np.linalg.norm(scaled(vector, -power))), power)


def equality_residual(level: Level, x: np.ndarray) -> float:
    r""":math:`\|A x - b\|_2` as :math:`s \|(A/s) x - b/s\|_2`: the product :math:`A x` never
    overflows where the residual itself does not (the same number at normal scale)."""
    power = exponent(largest(level.A))
    return scaled_number(norm(scaled(level.A, -power) @ x - scaled(level.b, -power)), power)


def inequality_violation(level: Level, x: np.ndarray) -> float:
    r""":math:`\|\max(0, C x - d)\|_2`, computed on :math:`(C/s, d/s)` like :func:`equality_residual`."""
    power = exponent(largest(level.C))
    C, d = scaled(level.C, -power), scaled(level.d, -power)
    return scaled_number(norm(np.maximum(C @ x - d, 0.0)), power)
