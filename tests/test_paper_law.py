"""The paper's law as printed (eqs. 4, 5, 12, 20) and its erratum (docs/design.md section 2)."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.control.controller import Controller
from vlink.solvers.paper import paper_law
from vlink.solvers.pseudo_inverse import pseudo_inverse
from vlink.tasks import Posture, TargetClosure, TaskStack, Tracking

ERRATUM_TOL = 1e-12  # J_1 (I - J_1^# J_1) is zero up to round-off of order eps * ||N||
EQ12_TOL = 1e-12


def random_chain_q(chain: vlink.Chain, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low = np.maximum(chain.model.lowerPositionLimit, -3.0)
    high = np.minimum(chain.model.upperPositionLimit, 3.0)
    return rng.uniform(low, high)


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("which", ["planar", "samm"])
def test_erratum_J1_times_its_null_projector_is_zero(planar_chain, samm_chain, which, seed, weighted):
    chain = planar_chain if which == "planar" else samm_chain
    q = random_chain_q(chain, seed)
    J_t = chain.target_jacobian(q)
    n = chain.model.nv
    W = np.random.default_rng(seed).uniform(0.2, 3.0, n) if weighted else None
    J_t_pinv = pseudo_inverse(J_t, W)
    J_1 = np.eye(n) - J_t_pinv @ J_t  # N, eqs. (16)-(19)
    J_1_pinv = pseudo_inverse(J_1, W)
    product = J_1 @ (np.eye(n) - J_1_pinv @ J_1)
    assert np.abs(product).max() < ERRATUM_TOL
    # and the whole paper law: eq. (20) == eq. (12), whatever xi_2 is.
    rng = np.random.default_rng(100 + seed)
    result = paper_law(J_t, rng.normal(size=J_t.shape[0]), rng.normal(size=n), 1e3 * rng.normal(size=n), weights=W)
    assert np.abs(result.task1_term).max() < 1e3 * ERRATUM_TOL
    assert np.allclose(result.x, result.x_eq12, atol=1e3 * ERRATUM_TOL, rtol=0)


@pytest.mark.parametrize("seed", range(10))
def test_eq12_with_identity_weight_is_gradient_projection(samm_chain, seed):
    """W = I: N^# = N and N J_t^# = 0, so (12) = J_t^# X_t + N G J_H^T F_H."""
    q = random_chain_q(samm_chain, seed)
    J_t = samm_chain.target_jacobian(q)
    rng = np.random.default_rng(seed)
    xdot, xi = rng.normal(size=3), rng.normal(size=samm_chain.model.nv)
    result = paper_law(J_t, xdot, xi)
    J_pinv = np.linalg.pinv(J_t)
    N = np.eye(samm_chain.model.nv) - J_pinv @ J_t
    assert np.allclose(result.x_eq12, J_pinv @ xdot + N @ xi, atol=EQ12_TOL, rtol=0)
    assert np.allclose(N @ J_pinv, 0.0, atol=EQ12_TOL)


def test_weighted_pseudo_inverse_is_eq5(samm_chain):
    q = random_chain_q(samm_chain, 1)
    J = samm_chain.target_jacobian(q)
    W = np.diag(np.linspace(0.5, 2.0, samm_chain.model.nv))
    assert np.allclose(pseudo_inverse(J, np.diag(W)), W @ J.T @ np.linalg.inv(J @ W @ J.T), atol=1e-12)


def test_paper_controller_tracking_has_no_effect(planar_chain):
    """The erratum in closed loop: under 'paper', Task 1 through eq. (20) does nothing."""
    stack = TaskStack([TargetClosure(planar_chain), Tracking(planar_chain, range_goal=1.0, gain=2.0)])
    controller = Controller(planar_chain, stack, method="paper")
    q = planar_chain.configuration([0.0, 0.3, -0.4], [1.5, 1.0])
    command = controller.step(q)
    assert np.allclose(command.q_dot, 0.0, atol=1e-12)  # static target: nothing moves the robot
    priority = Controller(planar_chain, stack, method="priority").step(q)
    assert np.linalg.norm(priority.q_dot) > 0.1  # the priority law does track


def test_paper_refuses_general_tasks(planar_chain):
    from vlink.tasks import Visibility

    stack = TaskStack([TargetClosure(planar_chain), Visibility(planar_chain, form="distance")])
    with pytest.raises(vlink.InvalidInput, match="force"):
        Controller(planar_chain, stack, method="paper", distances=object())


def test_paper_needs_the_closure_first(planar_chain):
    with pytest.raises(vlink.InvalidInput, match="closure"):
        Controller(planar_chain, TaskStack([Posture(planar_chain)]), method="paper")


def test_unit_weights_give_the_unweighted_law_also_when_the_closure_has_full_column_rank():
    """With W = I given as weights the law takes its weighted path (N's W-inverse by SVD),
    without weights the shortcut N^+ = N; both must agree. When J_t has full column rank, N
    is round-off alone: its rank is decided against ||L||, not against its own size."""
    rng = np.random.default_rng(3)
    for rows, cols in ((4, 3), (3, 3), (2, 5), (3, 12)):
        J, xdot, xi = rng.normal(size=(rows, cols)), rng.normal(size=rows), rng.normal(size=cols)
        plain = paper_law(J, xdot, xi).x
        weighted = paper_law(J, xdot, xi, weights=np.ones(cols)).x
        np.testing.assert_allclose(weighted, plain, rtol=0.0, atol=1e-12)
