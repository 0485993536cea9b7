"""Backend "daqp"'s compiled certificate gives the numpy certificate's verdicts.

The certificate (vlink.solvers.daqp_certificate, called by
vlink.solvers.daqp_hierarchy.certified) is the proof that DAQP's answer is the cascade's:
it must accept and refuse exactly where the numpy form it replaced does
(tests/daqp_certificate_reference.py). Checked on DAQP's own answers (the ones a solve
certifies), the cascade's, and those answers moved off the optimum (which both must refuse
when moved far enough, the optimum being unique), over the random stacks of tests/test_hqp.py
and the closed loops whose stacks the certificate found hardest (planar-visibility's include
the ones that fall back). Each branch of the kernel is reached: a certificate, a refusal,
other multipliers looked for (verdict SIGNED), rows too close to dependent to call.
"""

from __future__ import annotations

import numpy as np
import pytest
from daqp_certificate_reference import certified_numpy
from factories import random_bounds, random_equality_stack, random_mixed_stack, rng_for, scaled_levels

import vlink
from vlink.solvers import daqp_certificate
from vlink.solvers.daqp_hierarchy import DaqpHierarchicalQP, StackedRows, certified


def daqp_answers(solver, prepared):
    """DAQP's answers to ``prepared``, uncertified: the first call's, then the second's from it (the
    one a solve certifies when it refuses the first); a failed call's is left out."""
    stacked = StackedRows.of(prepared)
    problem = solver._problem(prepared, stacked)
    first = solver._call(problem, stacked.layout, None)[0]
    if first is None:
        return []
    second = solver._call(problem, stacked.layout, first)[0]
    return [first] if second is None else [first, second]


def _kernel_verdict(prepared, y):
    stacked = StackedRows.of(prepared)
    return int(daqp_certificate.verdict(stacked.J, stacked.rhs, np.array(y, dtype=float), prepared.lower,
                                        prepared.upper, stacked.layout.is_in, stacked.layout.starts))


class Verdicts:
    """Compares the two certificates on answers of prepared stacks, counting what it saw."""

    def __init__(self) -> None:
        self.solver = DaqpHierarchicalQP()
        self.rng = rng_for(77)
        self.counts = {"accepted": 0, "refused": 0, "signed": 0, "moved": 0}

    def same(self, prepared, y, context) -> bool:
        stacked = StackedRows.of(prepared)
        compiled, reference = certified(prepared, y, stacked), certified_numpy(prepared, y, stacked)
        assert compiled == reference, context
        self.counts["accepted" if compiled else "refused"] += 1
        self.counts["signed"] += _kernel_verdict(prepared, y) == daqp_certificate.SIGNED
        return compiled

    def check(self, prepared, context) -> None:
        """DAQP's answer, the cascade's, and both moved (far: refused; near: the same verdict)."""
        if not prepared.size:
            return
        answers = daqp_answers(self.solver, prepared)
        optimum = self.solver.cascade.solve_prepared(prepared, start=0.0)
        answers.append(np.ldexp(optimum.x, -prepared.variable))
        for y in answers:
            self.same(prepared, y, context)
            for size in (1e-3, 1e-7, 1e-10):
                step = self.rng.normal(size=y.size)
                moved = y + size * (1.0 + np.abs(y).max()) * step / np.linalg.norm(step)
                if self.same(prepared, moved, (context, size)) and size == 1e-3:
                    pytest.fail(f"an answer moved by 1e-3 was certified: {context}")
                self.counts["moved"] += 1


def test_the_random_stacks_of_the_hqp_tests() -> None:
    verdicts = Verdicts()
    cascade = verdicts.solver.cascade
    for seed in range(150):
        rng = rng_for(90_000 + seed)
        n = int(rng.integers(2, 16))
        levels = (random_equality_stack(rng, n=n) if seed % 4 == 0 else
                  random_mixed_stack(rng, n=n, independent=bool(seed % 3)))
        if seed % 5 == 1:  # another scale: the normalized stack is the same problem
            levels = scaled_levels(levels, 10.0 ** float(rng.integers(-100, 100)), "levels")
        for bounds in (None, random_bounds(rng, n, width=float(rng.uniform(0.01, 2.0)))):
            verdicts.check(cascade.prepare(levels, bounds=bounds), seed)
    counts = verdicts.counts
    assert counts["accepted"] > 100 and counts["refused"] > 100 and counts["moved"] > 1000, counts
    assert counts["signed"] > 0, counts  # other multipliers looked for (_signed_balance after the kernel)


def test_dependent_and_nearly_dependent_rows() -> None:
    """Rows repeated (dependent: dropped), rows 1e-9 apart (between DEPENDENT and UNCERTAIN: too close
    to call, refused by both), rows 1e-7 apart (between UNCERTAIN and INDEPENDENT: dropped, the rest
    must balance) and a line of sight under a level holding every joint."""
    verdicts = Verdicts()
    cascade = verdicts.solver.cascade
    rng = rng_for(3)
    n = 6
    A = rng.normal(size=(3, n))
    direction = rng.normal(size=(1, n))
    cases = {
        "repeated": [vlink.Level(A=A, b=np.ones(3)), vlink.Level(A=A[:2], b=np.ones(2))],
        "repeated inequality": [vlink.Level(C=A, d=-np.ones(3)), vlink.Level(C=A[:1], d=-np.ones(1))],
    }
    for label, apart in (("near", 1e-9), ("nearly", 1e-7)):
        near = A[:1] + apart * direction
        cases[label] = [vlink.Level(A=A, b=np.ones(3)), vlink.Level(A=near, b=np.ones(1))]
        cases[f"{label} inequality"] = [vlink.Level(C=A, d=-np.ones(3)), vlink.Level(C=near, d=-np.ones(1)),
                                         vlink.Level(A=np.eye(n), b=np.ones(n))]
    cases.update({
        # y = 0 is the optimum: b = (1, -1) is (1, -1)'s multiple, but the QR's kept rows e_1, e_2
        # give it multipliers (1, -1): the dependent third row's are the right ones (verdict SIGNED).
        "other multipliers": [vlink.Level(C=np.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]]), d=np.zeros(3)),
                              vlink.Level(A=np.eye(2), b=np.array([1.0, -1.0]))],
        "every joint held": [vlink.Level(C=A[:1], d=-np.ones(1)), vlink.Level(A=np.eye(n), b=rng.normal(size=n)),
                             vlink.Level(A=A[1:], b=np.ones(2))],
    })
    bounds = (np.full(n, -0.5), np.full(n, 0.5))
    for name, levels in cases.items():
        for b in (None, (bounds[0][:levels[0].n], bounds[1][:levels[0].n])):
            verdicts.check(cascade.prepare(levels, bounds=b), name)
    counts = verdicts.counts
    assert counts["refused"] > 0 and counts["accepted"] > 0 and counts["signed"] > 0, counts


@pytest.mark.parametrize(("name", "steps"), [("samm-visibility", 620), ("planar-visibility", 1200)])
def test_the_stacks_of_the_visibility_loops(name: str, steps: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every stack of the closed loops whose certificates needed other multipliers and freed rows
    (test_hqp_daqp's test_the_visibility_loops_stay_on_the_fast_path), and the 18 of
    planar-visibility's that fall back."""
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build

    built = build(bundled_scenario(name).with_overrides(duration=0.01 * (steps + 2)), "hqp")
    solver = built.controller.solver
    prepared_stacks = []
    solve = solver.solve

    def recording(levels, **options):
        prepared_stacks.append(solver.cascade.prepare(levels, bounds=options.get("bounds")))
        return solve(levels, **options)

    monkeypatch.setattr(solver, "solve", recording)
    for k in range(steps):
        built.simulation.step(k)
    monkeypatch.undo()
    verdicts = Verdicts()
    for k, prepared in enumerate(prepared_stacks[::2] if name == "samm-visibility" else prepared_stacks):
        verdicts.check(prepared, (name, k))
    counts = verdicts.counts
    # (Neither loop needs other multipliers any more: a row freed by a level above settles its signs.)
    assert counts["accepted"] > steps // 3 and counts["refused"] > 0, counts


def test_daqp_s_arrays_are_the_numpy_form_s_bit_for_bit() -> None:
    """The two DAQP calls' arrays (daqp_problem, shifted) are the numpy form's, exactly: DAQP's
    second answer moves with the round-off of its sides, and the certificate's borderline
    stacks with it."""
    from vlink.solvers.daqp_hierarchy import INF
    from vlink.solvers.levels import identity_rows

    cascade = vlink.HierarchicalQP("proxsuite")
    for seed in range(60):
        rng = rng_for(95_000 + seed)
        n = int(rng.integers(2, 16))
        levels = random_mixed_stack(rng, n=n)
        bounds = random_bounds(rng, n) if seed % 2 else None
        prepared = cascade.prepare(levels, bounds=bounds)
        stacked = StackedRows.of(prepared)
        A, high, low = daqp_certificate.daqp_problem(stacked.J, stacked.rhs, prepared.lower, prepared.upper,
                                                     stacked.layout.is_in)
        b_upper = np.concatenate([np.minimum(prepared.upper, INF), stacked.rhs, np.zeros(n)])
        b_lower = np.concatenate([np.maximum(prepared.lower, -INF), np.where(stacked.layout.is_in, -INF, stacked.rhs),
                                  np.zeros(n)])
        assert np.array_equal(A, np.concatenate([stacked.J, identity_rows(n)])) and A.flags.writeable
        assert np.array_equal(high, np.where(b_upper >= INF, INF, b_upper)), seed
        assert np.array_equal(low, np.where(b_lower <= -INF, -INF, b_lower)), seed
        y = rng.normal(size=n)
        shift = np.concatenate([y, A @ y])
        high, low = daqp_certificate.shifted(y, A @ y, high, low)
        assert np.array_equal(high, np.where(b_upper >= INF, INF, b_upper - shift)), seed
        assert np.array_equal(low, np.where(b_lower <= -INF, -INF, b_lower - shift)), seed


def _wedge(apart: float, n: int = 8) -> tuple[list, tuple[np.ndarray, np.ndarray]]:
    """A wedge of two inequality rows ``apart`` from parallel (as two close pairs of one obstacle give), both
    held at the answer: the level below pulls past both."""
    rng = rng_for(0)
    c0 = rng.normal(size=n)
    c0 /= np.linalg.norm(c0)
    others = rng.normal(size=(2, n))
    c3 = c0 + apart * rng.normal(size=n)
    levels = [vlink.Level(C=np.vstack([c0, others, c3]), d=np.array([0.0, 5.0, 5.0, 0.0])),
              vlink.Level(A=np.eye(n), b=c0 + 0.3 * rng.normal(size=n))]
    return levels, (np.full(n, -3.0), np.full(n, 3.0))


@pytest.mark.parametrize("apart", [1e-9, 3e-8, 1e-7])
def test_two_held_rows_nearly_parallel(apart: float) -> None:
    """Between UNCERTAIN and INDEPENDENT the certificate drops the second row, the first balances alone, and
    DAQP's answer is the cascade's (the fast path); between DEPENDENT and UNCERTAIN it refuses (too close to
    call) and the cascade answers. Both certificates agree."""
    from test_hqp_daqp import assert_same

    from vlink.solvers.daqp_hierarchy import UNCERTAIN

    levels, bounds = _wedge(apart)
    solver = DaqpHierarchicalQP()
    prepared = solver.cascade.prepare(levels, bounds=bounds)
    stacked = StackedRows.of(prepared)
    answers = daqp_answers(solver, prepared)
    assert len(answers) == 2
    for y in answers:  # each call's answer: a solve certifies the first, or else the second
        held = stacked.J @ y - stacked.rhs >= -1e-9
        assert held[0] and held[3]  # both near rows are held: the case is exercised
        fast = certified(prepared, y, stacked)
        assert fast == certified_numpy(prepared, y, stacked) == (apart > UNCERTAIN)
    _, cascade = vlink.solve_levels(levels, bounds=bounds, backend="proxsuite")
    _, daqp = vlink.solve_levels(levels, bounds=bounds, backend="daqp")
    assert_same(cascade, daqp, apart, bounds)
    assert daqp.backend == ("daqp" if fast else "daqp->proxsuite")


def test_the_certificate_s_qr_is_lapack_s() -> None:
    """The kernel's Householder QR (daqp_certificate._distance, _reflect) against numpy's (LAPACK):
    the same R, signs included, and the same Q^T g, to round-off; the distances |R_cc| before each
    reflection are R's diagonal; a column with nothing below its diagonal is left as it is."""
    rng = rng_for(97)
    for _ in range(60):
        n, size = int(rng.integers(1, 13)), int(rng.integers(1, 30))
        M = rng.standard_normal((n, size))
        if rng.random() < 0.3:  # a column already reduced (zeros below the diagonal)
            c = int(rng.integers(0, min(n, size)))
            M[c + 1:, c] = 0.0
        g = rng.standard_normal(n)
        Q, R = np.linalg.qr(M)
        work, tau = M.copy(), np.zeros(min(n, size))
        for c in range(min(n, size)):
            distance = daqp_certificate._distance(work, c)
            assert distance == pytest.approx(abs(R[c, c]), rel=1e-12, abs=1e-14)
            daqp_certificate._reflect(work, c, size, tau, distance)
        np.testing.assert_allclose(np.triu(work[: min(n, size)]), R, rtol=0.0, atol=1e-12)
        applied = g.copy()
        for r in range(min(n, size)):  # Q^T g, as the kernel applies the reflections
            v = np.r_[1.0, work[r + 1:, r]]
            applied[r:] -= tau[r] * (v @ applied[r:]) * v
        np.testing.assert_allclose(applied[: min(n, size)], Q.T @ g, rtol=0.0, atol=1e-12)
