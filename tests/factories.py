"""Seeded random priority stacks for the solver tests.

Every function takes a ``numpy.random.Generator`` so a failing case is reproduced
from its seed alone. Stacks are highest priority first, like vlink's solvers.
"""

from __future__ import annotations

import numpy as np

import vlink

EQUALITY_KINDS = ("random", "rank_deficient", "duplicate", "conflicting", "dependent", "scaled")


def rng_for(seed: int) -> np.random.Generator:
    """The generator of one test case."""
    return np.random.default_rng(seed)


def random_rows(rng: np.random.Generator, m: int, n: int, rank: int | None = None) -> np.ndarray:
    """An ``(m, n)`` Gaussian matrix, of rank ``rank`` if given (a product of two thin ones)."""
    if rank is None or rank >= min(m, n):
        return rng.normal(size=(m, n))
    return rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))


def equality_level(
    rng: np.random.Generator, n: int, higher: list[vlink.Level], kind: str, name: str = ""
) -> vlink.Level:
    """One equality level of the given ``kind`` (see :data:`EQUALITY_KINDS`).

    - ``random``: 1 to n/2 independent rows.
    - ``rank_deficient``: more rows than its rank.
    - ``duplicate``: a copy of a higher level's rows, with the same or another target.
    - ``conflicting``: rows in the span of the higher levels with other targets.
    - ``dependent``: some rows from the higher span, some new ones.
    - ``scaled``: random rows of widely different norms (1e-2 to 1e2).
    """
    m = int(rng.integers(1, max(2, n // 2) + 1))
    spans = np.vstack([level.A for level in higher if level.n_eq]) if any(l.n_eq for l in higher) else None
    if kind in ("duplicate", "conflicting", "dependent") and spans is None:
        kind = "random"
    if kind == "random":
        A = random_rows(rng, m, n)
    elif kind == "rank_deficient":
        m = max(m, 3)
        A = random_rows(rng, m, n, rank=int(rng.integers(1, m)))
    elif kind == "duplicate":
        source = [level for level in higher if level.n_eq][int(rng.integers(0, sum(1 for l in higher if l.n_eq)))]
        A = np.array(source.A)
        b = np.array(source.b) if rng.random() < 0.5 else rng.normal(size=source.n_eq)
        return vlink.Level(A=A, b=b, name=name or "duplicate")
    elif kind == "conflicting":
        A = rng.normal(size=(m, spans.shape[0])) @ spans
    elif kind == "dependent":
        k = int(rng.integers(1, m + 1))
        A = np.vstack([rng.normal(size=(k, spans.shape[0])) @ spans, random_rows(rng, m, n)])
    elif kind == "scaled":
        A = random_rows(rng, m, n) * (10.0 ** rng.uniform(-2, 2, size=(m, 1)))
    else:  # pragma: no cover - test helper misuse
        raise ValueError(kind)
    return vlink.Level(A=A, b=rng.normal(size=A.shape[0]), name=name or kind)


def random_equality_stack(
    rng: np.random.Generator, n: int | None = None, n_levels: int | None = None
) -> list[vlink.Level]:
    """3-4 equality levels over 12-30 variables, of random kinds (degenerate ones included)."""
    n = int(rng.integers(12, 31)) if n is None else n
    n_levels = int(rng.integers(3, 5)) if n_levels is None else n_levels
    levels: list[vlink.Level] = []
    for k in range(n_levels):
        kind = EQUALITY_KINDS[int(rng.integers(0, len(EQUALITY_KINDS)))]
        levels.append(equality_level(rng, n, levels, kind, name=f"L{k}:{kind}"))
    return levels


def inequality_level(
    rng: np.random.Generator, n: int, m: int | None = None, margin: float = 0.0, with_equalities: bool = False
) -> vlink.Level:
    """Rows ``C x <= d`` with random ``C`` and ``d ~ N(margin, 1)``: ``d < 0`` rows exclude 0.

    With ``with_equalities`` the level also gets 1-3 equality rows.
    """
    m = int(rng.integers(1, max(2, n // 3) + 1)) if m is None else m
    C = rng.normal(size=(m, n))
    d = rng.normal(loc=margin, size=m)
    if with_equalities:
        k = int(rng.integers(1, 4))
        return vlink.Level(A=rng.normal(size=(k, n)), b=rng.normal(size=k), C=C, d=d, name="mixed")
    return vlink.Level(C=C, d=d, name="inequalities")


def random_bounds(rng: np.random.Generator, n: int, width: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``lower < upper`` with random centres near 0 and widths up to ``width`` (some one-sided)."""
    centre = rng.normal(scale=0.3 * width, size=n)
    half = rng.uniform(0.05, 1.0, size=n) * width
    lower, upper = centre - half, centre + half
    lower[rng.random(n) < 0.1] = -np.inf
    upper[rng.random(n) < 0.1] = np.inf
    return lower, upper


def random_mixed_stack(
    rng: np.random.Generator,
    n: int | None = None,
    n_levels: int | None = None,
    independent: bool = False,
) -> list[vlink.Level]:
    """3-4 levels mixing equality, inequality and mixed levels over 12-30 variables.

    With ``independent`` the equality rows of the whole stack are few (at most n/2)
    and random, so linearly independent: a dense reference with them as equality
    constraints (quadprog) is well posed. Without it, equality levels may be of any
    degenerate kind of :func:`equality_level`.
    """
    n = int(rng.integers(12, 31)) if n is None else n
    n_levels = int(rng.integers(3, 5)) if n_levels is None else n_levels
    levels: list[vlink.Level] = []
    budget = n // 2
    for k in range(n_levels):
        choice = rng.random()
        if choice < 0.4:
            levels.append(inequality_level(rng, n, margin=float(rng.uniform(-1.0, 0.5))))
        elif choice < 0.65 and (not independent or budget >= 3):
            level = inequality_level(rng, n, with_equalities=True)
            budget -= level.n_eq
            levels.append(level)
        elif independent:
            m = int(rng.integers(1, max(2, min(budget, n // 4)) + 1))
            if budget < m:
                levels.append(inequality_level(rng, n))
                continue
            budget -= m
            levels.append(vlink.Level(A=rng.normal(size=(m, n)), b=rng.normal(size=m), name=f"L{k}:random"))
        else:
            kind = EQUALITY_KINDS[int(rng.integers(0, len(EQUALITY_KINDS)))]
            levels.append(equality_level(rng, n, levels, kind, name=f"L{k}:{kind}"))
    return levels


# -- stacks at another scale (tests/test_solver_scale.py, tests/test_hqp_daqp.py) --------------
def scaled_levels(levels: list[vlink.Level], s: float, mode: str) -> list[vlink.Level]:
    """``levels`` with their matrices and right-hand sides (``mode="levels"``) or only
    their right-hand sides (``mode="answer"``) times ``s``."""
    matrix = s if mode == "levels" else 1.0
    out = []
    for level in levels:
        parts = {}
        if level.n_eq:
            parts.update(A=level.A * matrix, b=level.b * s)
        if level.n_in:
            parts.update(C=level.C * matrix, d=level.d * s)
        out.append(vlink.Level(name=level.name, **parts))
    return out


def scaled_bounds(bounds: tuple[np.ndarray, np.ndarray] | None, s: float, mode: str):
    if bounds is None or mode == "levels":
        return bounds
    return bounds[0] * s, bounds[1] * s


def expected_factor(s: float, mode: str) -> float:
    return 1.0 if mode == "levels" else s
