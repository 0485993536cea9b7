"""The compiled joint-box check (vlink.control.joint_box) against the saturation's numpy first pass.

``Controller._saturate`` runs its loop only when ``past_the_box`` says its first pass would
fix a joint, so the two must agree on every box: finite and infinite limits (the pseudo-joints
have some), commands inside, on and past the bounds, ties, and non-finite commands.
"""

from __future__ import annotations

import numpy as np
import pytest

from factories import rng_for
from vlink.control.controller import SATURATION_TOL
from vlink.control.joint_box import past_the_box


def _first_pass(x, q, q_index, v_index, low, high, dt):
    """The loop's first pass (Controller._position_box, _joint_bounds and _saturate's test) in numpy."""
    values = q[q_index]
    with np.errstate(invalid="ignore", over="ignore"):
        lower = np.where(np.isfinite(low), np.minimum((low - values) / dt, 0.0), -np.inf)
        upper = np.where(np.isfinite(high), np.maximum((high - values) / dt, 0.0), np.inf)
    finite = np.isfinite(lower) | np.isfinite(upper)
    lower, upper, v_index = lower[finite], upper[finite], v_index[finite]
    if v_index.size == 0:
        return False
    command = x[v_index]
    if not np.isfinite(command).all():
        return False
    excess = np.maximum(command - upper, lower - command)
    worst = int(np.argmax(excess))
    return bool(excess[worst] > SATURATION_TOL * (1.0 + max(-float(lower[worst]), float(upper[worst]))))


@pytest.mark.parametrize("seed", range(300))
def test_the_compiled_check_is_the_first_pass(seed):
    rng = rng_for(seed)
    k, dt = int(rng.integers(0, 8)), 0.01
    q = rng.uniform(-2.0, 2.0, k + 3)
    q_index = rng.permutation(k + 3)[:k]
    v_index = np.sort(rng.permutation(k + 3)[:k])
    low, high = q[q_index] - rng.uniform(-0.01, 0.5, k), q[q_index] + rng.uniform(-0.01, 0.5, k)
    low[rng.random(k) < 0.2], high[rng.random(k) < 0.2] = -np.inf, np.inf
    x = rng.uniform(-60.0, 60.0, k + 3)
    if seed % 5 == 0 and k:  # on a bound, give or take the tolerance
        j = int(rng.integers(k))
        bound = max((high[j] - q[q_index[j]]) / dt, 0.0)
        x[v_index[j]] = bound * (1.0 + rng.choice([-1e-12, 0.0, 1e-12]))
    if seed % 7 == 0 and k:
        x[v_index[int(rng.integers(k))]] = rng.choice([np.nan, np.inf])
    finite_low, finite_high = np.isfinite(low), np.isfinite(high)
    q_read_only = q.copy()
    q_read_only.setflags(write=False)
    assert past_the_box(x, q_read_only, q_index, v_index, low, high, finite_low, finite_high, dt, SATURATION_TOL) \
        == _first_pass(x, q, q_index, v_index, low, high, dt)


@pytest.mark.parametrize("factor", [0.5, 0.99, 1.01, 2.0])
@pytest.mark.parametrize("bound", [0.0, 0.3, 40.0])
def test_the_tolerance_scales_with_the_bound(factor, bound):
    """Past the upper bound by `factor` times SATURATION_TOL (1 + bound): fixed only past 1x."""
    dt = 0.01
    q = np.zeros(3)
    q.setflags(write=False)
    index = np.arange(3)
    high = np.array([bound * dt, 1.0, 1.0])
    low = np.array([0.0, -1.0, -1.0])  # joint 0's box is [0, bound]: its size is the bound
    x = np.zeros(3)
    x[0] = bound + factor * SATURATION_TOL * (1.0 + bound)
    finite = np.ones(3, dtype=bool)
    expected = _first_pass(x, np.zeros(3), index, index, low, high, dt)
    assert expected == (factor > 1.0)
    assert past_the_box(x, q, index, index, low, high, finite, finite, dt, SATURATION_TOL) == expected


def _numpy_bounds(q, q_index, v_index, low, high, dt, velocity_limit, nv):
    """hqp's bounds as the controller formed them in numpy before step_bounds (vlink 0.x, Controller.bounds)."""
    lower, upper = np.full(nv, -np.inf), np.full(nv, np.inf)
    values = q[q_index]
    with np.errstate(invalid="ignore", over="ignore"):
        lower[v_index] = np.where(np.isfinite(low), np.minimum((low - values) / dt, 0.0), -np.inf)
        upper[v_index] = np.where(np.isfinite(high), np.maximum((high - values) / dt, 0.0), np.inf)
    robot = slice(0, velocity_limit.size)
    lower[robot] = np.minimum(np.maximum(lower[robot], -velocity_limit), 0.0)
    upper[robot] = np.maximum(np.minimum(upper[robot], velocity_limit), 0.0)
    return lower, upper


@pytest.mark.parametrize("seed", range(200))
def test_the_compiled_bounds_are_the_numpy_bounds(seed):
    from vlink.control.joint_box import step_bounds

    rng = rng_for(1000 + seed)
    nv = int(rng.integers(1, 10))
    k, robot_nv, dt = int(rng.integers(0, nv + 1)), int(rng.integers(0, nv + 1)), float(rng.choice([0.01, 0.05]))
    q = rng.uniform(-2.0, 2.0, nv + 1)
    q_index, v_index = rng.permutation(nv + 1)[:k], np.sort(rng.permutation(nv)[:k])
    # Limits around q, some already passed (a joint outside its limits), some infinite.
    low, high = q[q_index] - rng.uniform(-0.05, 0.5, k), q[q_index] + rng.uniform(-0.05, 0.5, k)
    low[rng.random(k) < 0.25], high[rng.random(k) < 0.25] = -np.inf, np.inf
    velocity_limit = rng.uniform(0.1, 30.0, robot_nv)
    velocity_limit[rng.random(robot_nv) < 0.2] = np.inf
    q.setflags(write=False)
    velocity_limit.setflags(write=False)
    lower, upper = np.empty(nv), np.empty(nv)
    step_bounds(q, q_index, v_index, low, high, np.isfinite(low), np.isfinite(high), dt, velocity_limit, lower, upper)
    expected_lower, expected_upper = _numpy_bounds(q, q_index, v_index, low, high, dt, velocity_limit, nv)
    np.testing.assert_array_equal(lower, expected_lower)
    np.testing.assert_array_equal(upper, expected_upper)
    assert (lower <= 0.0).all() and (upper >= 0.0).all()  # feasible: holding still is always allowed


def test_a_controller_s_bounds_are_the_numpy_bounds_of_its_joints(samm_chain):
    import vlink
    from vlink.tasks import TargetClosure, TaskStack, Tracking

    controller = vlink.Controller(samm_chain, TaskStack([TargetClosure(samm_chain), Tracking(samm_chain, 1.5)]),
                                  method="hqp")
    rng = rng_for(7)
    model = samm_chain.model
    for _ in range(20):
        q = samm_chain.configuration(samm_chain.robot.neutral() + rng.uniform(-1.0, 1.0, samm_chain.robot_nq),
                                     rng.uniform([-1.0, -1.0, 0.5], [1.0, 1.0, 3.0]))
        _, q_index, v_index, low, high, _, _ = controller._bounded_joints_of(controller.bound_virtual_joints)
        for given in (q, q.tolist()):  # a list is checked and taken as the state's q would be
            lower, upper = controller.bounds(given)
            expected = _numpy_bounds(q, q_index, v_index, low, high, controller.dt, controller.velocity_limit, model.nv)
            np.testing.assert_array_equal(lower, expected[0])
            np.testing.assert_array_equal(upper, expected[1])
    with pytest.raises(vlink.InvalidInput, match="q"):
        controller.bounds(np.full(model.nq, np.nan))


def _numpy_rates(phi_dot, limit):
    """The command's rates as Controller._command made them before the kernel: the scale over the
    finite limits (a Python max of the ratios), q_dot *= scale, then np.minimum(np.maximum(q_dot, -limit), limit)."""
    q_dot = phi_dot[: limit.size].copy()
    finite = np.isfinite(limit)
    ratios = [abs(rate) / bound for rate, bound in zip(q_dot[finite].tolist(), limit[finite].tolist())]
    peak = max(ratios) if ratios else 0.0
    scale = 1.0 if peak <= 1.0 else 1.0 / peak
    if scale < 1.0:
        q_dot *= scale
    return np.minimum(np.maximum(q_dot, -limit), limit), scale


@pytest.mark.parametrize("seed", range(200))
def test_the_command_s_rates_are_the_numpy_form_bit_for_bit(seed):
    """limited_rates against the numpy form: inside and past the limits, infinite limits (all, some,
    none), rates at a limit exactly, signed zeros; the same q_dot bytes and the same scale."""
    from vlink.control.joint_box import limited_rates

    rng = rng_for(5000 + seed)
    n = int(rng.integers(1, 10))
    limit = rng.uniform(0.1, 3.0, n)
    limit[rng.random(n) < [0.0, 0.3, 1.0][seed % 3]] = np.inf
    limit.setflags(write=False)
    phi_dot = rng.standard_normal(n + int(rng.integers(0, 4))) * 10.0 ** rng.uniform(-3, 2)
    if seed % 5 == 0 and np.isfinite(limit[0]):
        phi_dot[0] = limit[0]  # at its limit exactly: no scale
    if seed % 7 == 0:
        phi_dot[rng.random(phi_dot.size) < 0.5] = -0.0
    q_dot = np.empty(n)
    scale = limited_rates(phi_dot, limit, q_dot)
    expected, expected_scale = _numpy_rates(phi_dot, limit)
    assert q_dot.tobytes() == expected.tobytes() and scale == expected_scale
    assert np.all(np.abs(q_dot) <= limit)
