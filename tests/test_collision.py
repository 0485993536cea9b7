"""Distances, witness points and their Jacobians (issue 3; docs/design.md eqs. 6-9).

Non-smooth points in the finite-difference tests are avoided, not hidden: a pair is
skipped when its one-sided difference quotients disagree by more than KINK_TOL
(the witness point is on an edge or a cap boundary, or the pair switches features),
and when it penetrates or nearly touches (L < 1 mm; EPA depths are less accurate).
Line-of-sight pairs whose nearest point is the target's end (fraction 1) are compared
too: there the range column of J_H moves H with the segment's end. Each test asserts
that enough pairs remain.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.reference_records import los_range_column, point_jacobian
from vlink.geometry.shapes import describe_shape, fit_capsule
from vlink.geometry.narrow_phase import pair_distance

ROOT = Path(__file__).resolve().parents[1]
ANALYTIC_TOL = 1e-9  # distances and witness points against closed forms [m]
JACOBIAN_TOL = 1e-9  # planar3 closed-form J_H
FD_STEP = 1e-5  # step of the central differences, along unit directions
FD_TOL = 2e-5  # |v^T J_H delta - dL/ds| for unit delta (GJK distances are good to ~1e-11 m)
KINK_TOL = 1e-3  # one-sided quotients farther apart than this: a non-smooth point, skipped
SEED = 7
Q_LOOK_FORWARD = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]


def shape_pair(a, pose_a, b, pose_b):
    return pair_distance(describe_shape("a", a), pose_a, describe_shape("b", b), pose_b)


def random_pose(rng, spread=1.0):
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-spread, spread, 3))


# -- analytic cases -------------------------------------------------------------------


def test_sphere_sphere_closed_form():
    rng = np.random.default_rng(SEED)
    for _ in range(50):
        r1, r2 = rng.uniform(0.05, 0.3, 2)
        pose_1, pose_2 = random_pose(rng), random_pose(rng)
        c1, c2 = pose_1.translation, pose_2.translation
        u = (c1 - c2) / np.linalg.norm(c1 - c2)
        distance, h, p, v = shape_pair(coal.Sphere(r1), pose_1, coal.Sphere(r2), pose_2)
        assert distance == pytest.approx(np.linalg.norm(c1 - c2) - r1 - r2, abs=ANALYTIC_TOL)
        np.testing.assert_allclose(h, c1 - r1 * u, atol=ANALYTIC_TOL)
        np.testing.assert_allclose(p, c2 + r2 * u, atol=ANALYTIC_TOL)
        np.testing.assert_allclose(v, u, atol=ANALYTIC_TOL)


def closest_on_segment(a, b, x):
    t = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return a + t * (b - a)


def test_sphere_capsule_closed_form():
    rng = np.random.default_rng(SEED + 1)
    for _ in range(50):
        radius, capsule_radius, length = rng.uniform(0.05, 0.2), rng.uniform(0.02, 0.2), rng.uniform(0.1, 1.0)
        pose_s, pose_c = random_pose(rng), random_pose(rng)
        a = pose_c.act(np.array([0.0, 0.0, -length / 2]))
        b = pose_c.act(np.array([0.0, 0.0, length / 2]))
        c = pose_s.translation
        s = closest_on_segment(a, b, c)
        u = (c - s) / np.linalg.norm(c - s)
        distance, h, p, v = shape_pair(coal.Sphere(radius), pose_s, coal.Capsule(capsule_radius, length), pose_c)
        assert distance == pytest.approx(np.linalg.norm(c - s) - radius - capsule_radius, abs=ANALYTIC_TOL)
        np.testing.assert_allclose(h, c - radius * u, atol=ANALYTIC_TOL)
        np.testing.assert_allclose(p, s + capsule_radius * u, atol=ANALYTIC_TOL)


def test_box_sphere_closed_form():
    rng = np.random.default_rng(SEED + 2)
    checked = 0
    for _ in range(100):
        size = rng.uniform(0.1, 0.8, 3)
        radius = rng.uniform(0.02, 0.2)
        pose_b, pose_s = random_pose(rng), random_pose(rng)
        local = pose_b.actInv(pose_s.translation)
        nearest = np.clip(local, -size / 2, size / 2)
        gap = float(np.linalg.norm(local - nearest))
        if gap < radius + 1e-3:  # the sphere's centre inside the box or touching: no simple closed form
            continue
        q_world = pose_b.act(nearest)
        u = (q_world - pose_s.translation) / gap
        distance, h, p, v = shape_pair(coal.Box(*size), pose_b, coal.Sphere(radius), pose_s)
        assert distance == pytest.approx(gap - radius, abs=ANALYTIC_TOL)
        np.testing.assert_allclose(h, q_world, atol=ANALYTIC_TOL)
        np.testing.assert_allclose(p, pose_s.translation + radius * u, atol=ANALYTIC_TOL)
        checked += 1
    assert checked > 30


def segment_cylinder_lateral(a, b, radius, half):
    """Closed form when the nearest points are the segment's interior and the cylinder's side.

    The segment's closest point to the (infinite) axis line, if interior to the segment
    and within the cylinder's height, and outside the radius, gives both witness points.
    """
    d = b - a
    e = np.array([0.0, 0.0, 1.0])
    w = a
    A, B, D, E = d @ d, d @ e, d @ w, e @ w
    den = A - B * B
    t = (B * E - D) / den
    s = (A * E - B * D) / den
    h = a + t * d
    axis_point = s * e
    rho = np.linalg.norm(h - axis_point)
    if not (0.02 < t < 0.98 and abs(s) < half - 0.02 and rho > radius + 0.02):
        return None
    return rho - radius, h, axis_point + radius * (h - axis_point) / rho


def test_segment_cylinder_closed_form():
    """The line of sight (a capsule of radius 0) against a cylinder, side and flat-face cases."""
    rng = np.random.default_rng(SEED + 3)
    radius, length = 0.2, 1.6
    cylinder = coal.Cylinder(radius, length)
    checked_side = checked_face = 0
    for _ in range(400):
        pose_cyl = random_pose(rng, 0.3)
        a_local, b_local = rng.uniform(-1.2, 1.2, 3), rng.uniform(-1.2, 1.2, 3)
        if rng.uniform() < 0.3:  # an endpoint over the top face
            a_local = np.r_[rng.uniform(-0.12, 0.12, 2), length / 2 + rng.uniform(0.05, 0.5)]
            b_local = a_local + np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(0.1, 1.0)]
        found = segment_cylinder_lateral(a_local, b_local, radius, length / 2)
        face = None
        if found is None:
            # Flat-face case: an endpoint above the top face, inside the disc, the other higher.
            top = a_local[2] > length / 2 + 0.05 and b_local[2] > a_local[2] + 0.05
            if top and np.hypot(*a_local[:2]) < radius - 0.02:
                face = a_local[2] - length / 2, a_local, np.array([a_local[0], a_local[1], length / 2])
            else:
                continue
        distance_ref, h_local, p_local = found if found is not None else face
        a, b = pose_cyl.act(a_local), pose_cyl.act(b_local)
        segment_length = np.linalg.norm(b - a)
        rotation = vlink.geometry.shapes.rotation_z_to((b - a) / segment_length)
        pose_seg = pin.SE3(rotation, (a + b) / 2)
        distance, h, p, v = shape_pair(coal.Capsule(0.0, segment_length), pose_seg, cylinder, pose_cyl)
        assert distance == pytest.approx(distance_ref, abs=ANALYTIC_TOL)
        np.testing.assert_allclose(h, pose_cyl.act(h_local), atol=ANALYTIC_TOL)
        np.testing.assert_allclose(p, pose_cyl.act(p_local), atol=ANALYTIC_TOL)
        if found is not None:
            checked_side += 1
        else:
            checked_face += 1
    assert checked_side > 20 and checked_face > 5


def test_penetration_gives_negative_distance_and_a_consistent_normal():
    distance, h, p, v = shape_pair(coal.Sphere(0.2), pin.SE3.Identity(), coal.Box(0.4, 0.4, 0.4), pin.SE3(
        np.eye(3), np.array([0.3, 0.0, 0.0])))
    assert distance == pytest.approx(-0.1, abs=1e-9)
    np.testing.assert_allclose(h - p, distance * v, atol=1e-9)
    np.testing.assert_allclose(v, [-1.0, 0.0, 0.0], atol=1e-9)  # from the box (obstacle) to the sphere


# -- occlusion predicate --------------------------------------------------------------


def segment_sphere_gap(a, b, c, radius):
    return float(np.linalg.norm(c - closest_on_segment(a, b, c))) - radius


@pytest.mark.parametrize("los_radius", [0.0, 0.05])
def test_occlusion_predicate_matches_segment_sphere_intersection(samm_chain, los_radius):
    chain = samm_chain
    rng = np.random.default_rng(SEED + 4)
    agree = blocked = 0
    for _ in range(40):
        q_robot = Q_LOOK_FORWARD + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 6)]
        camera = chain.camera_pose(q_robot)
        target = camera.act(np.array([0.0, 0.0, 0.0]) + np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(1.0, 3.0)])
        q = chain.configuration(q_robot, target)
        a_seg = camera.translation
        direction = (target - a_seg) / np.linalg.norm(target - a_seg)
        start = a_seg + min(los_radius, 0.5 * np.linalg.norm(target - a_seg)) * direction
        spheres = [vlink.Sphere(rng.uniform(0.05, 0.2), position=a_seg + rng.uniform(0, 1) * (target - a_seg)
                                + rng.normal(scale=0.25, size=3)) for _ in range(3)]
        world = vlink.World(spheres)
        gaps = [segment_sphere_gap(start, target, s.position, s.radius + los_radius) for s in spheres]
        if min(abs(g) for g in gaps) < 1e-6:  # tangency: either answer is right
            continue
        expected = min(gaps) <= 0.0
        query = DistanceQuery(chain, world, line_of_sight_radius=los_radius, exclude=[g.name for g in chain.collision_model.geometryObjects])
        query.place(q)
        assert query.is_occluded() == expected
        if not expected:  # when blocked, L is Coal's penetration depth, not this gap
            assert query.line_of_sight_clearance() == pytest.approx(min(gaps), abs=1e-9)
        agree += 1
        blocked += expected
    assert agree > 30 and 5 < blocked < agree - 5


# -- Jacobians against finite differences -------------------------------------------------


def pair_distances(query, q):
    return {(p.kind, p.body, p.obstacle): p for p in query.update(q)}


def check_rows_by_finite_differences(chain, query, configurations, rng):
    """Compare every pair's distance_rate_row with central differences along random directions."""
    model = chain.model
    compared = {"robot": 0, "line_of_sight": 0, "self": 0}
    for q in configurations:
        pairs = pair_distances(query, q)
        for _ in range(2):
            delta = rng.normal(size=model.nv)
            delta /= np.linalg.norm(delta)
            plus = pair_distances(query, pin.integrate(model, q, FD_STEP * delta))
            minus = pair_distances(query, pin.integrate(model, q, -FD_STEP * delta))
            for key, proximity in pairs.items():
                if proximity.distance < 1e-3 or key not in plus or key not in minus:
                    continue
                forward = (plus[key].distance - proximity.distance) / FD_STEP
                backward = (proximity.distance - minus[key].distance) / FD_STEP
                if abs(forward - backward) > KINK_TOL:
                    continue
                central = (plus[key].distance - minus[key].distance) / (2 * FD_STEP)
                assert proximity.distance_rate_row @ delta == pytest.approx(central, abs=FD_TOL), key
                compared["self" if proximity.obstacle_on_robot else proximity.kind] += 1
    return compared


def test_rows_match_finite_differences_planar3(planar_chain):
    chain = planar_chain
    rng = np.random.default_rng(SEED + 5)
    configurations, worlds = [], []
    for _ in range(6):
        q_robot = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0), rng.uniform(-1.5, 1.5)]
        camera = chain.camera_pose(q_robot)
        target = camera.act(np.r_[rng.uniform(1.0, 2.0), rng.uniform(-0.6, 0.6), 0.0])
        configurations.append(chain.configuration(q_robot, target[:2]))
    world = vlink.World([
        vlink.Sphere(0.1, position=(0.8, 0.9, 0.05)),
        vlink.Box((0.3, 0.2, 0.4), position=(1.2, -0.6, 0.0), rpy=(0.0, 0.0, 0.4)),
        vlink.Cylinder(0.1, 1.0, position=(-0.4, 0.8, 0.0), rpy=(0.2, 0.0, 0.0)),
        vlink.Capsule(0.08, 0.5, position=(1.6, 0.4, 0.1), rpy=(1.2, 0.3, 0.0)),
    ])
    query = DistanceQuery(chain, world, line_of_sight_radius=0.03, influence=math.inf)
    compared = check_rows_by_finite_differences(chain, query, configurations, rng)
    assert compared["robot"] > 20 and compared["line_of_sight"] > 10 and compared["self"] > 5, compared


def test_rows_match_finite_differences_samm(samm_chain):
    chain = samm_chain
    rng = np.random.default_rng(SEED + 6)
    configurations = []
    for _ in range(5):
        q_robot = Q_LOOK_FORWARD + np.r_[rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.3, 0.3, 6)]
        camera = chain.camera_pose(q_robot)
        configurations.append(chain.configuration(q_robot, camera.act(np.r_[rng.uniform(-0.4, 0.4, 2), 2.0])))
    world = vlink.World([
        vlink.Cylinder(0.12, 2.0, position=(1.6, 0.25, 1.0), rpy=(0.1, 0.0, 0.0)),
        vlink.Sphere(0.15, position=(1.0, -0.35, 1.3)),
        vlink.Box((0.4, 0.3, 0.2), position=(0.9, 0.1, 0.55), rpy=(0.0, 0.2, 0.5)),
        vlink.ConvexMesh(np.random.default_rng(0).normal(scale=0.1, size=(20, 3)), position=(0.5, -0.5, 1.2)),
    ])
    query = DistanceQuery(chain, world, line_of_sight_radius=0.02, influence=math.inf)
    compared = check_rows_by_finite_differences(chain, query, configurations, rng)
    assert compared["robot"] > 50 and compared["line_of_sight"] > 10 and compared["self"] > 10, compared


# The batched Jacobians of update() against the one-point-at-a-time formula: products
# reordered over a stack, so equal to round-off, not bit for bit.
BATCHED_JACOBIAN_TOLERANCE = 1e-12


@pytest.mark.parametrize("robot_name", ["planar3", "samm"])
def test_batched_point_jacobians_equal_the_per_pair_ones(robot_name, planar_chain, samm_chain):
    chain = planar_chain if robot_name == "planar3" else samm_chain
    rng = np.random.default_rng(SEED + 11)
    world = vlink.World([
        vlink.Cylinder(0.12, 2.0, position=(1.6, 0.25, 1.0), rpy=(0.1, 0.0, 0.0)),
        vlink.Sphere(0.15, position=(1.0, -0.35, 1.3)),
        vlink.Box((0.4, 0.3, 0.2), position=(0.9, 0.1, 0.55), rpy=(0.0, 0.2, 0.5)),
        vlink.Capsule(0.08, 0.5, position=(0.6, 0.4, 0.1), rpy=(1.2, 0.3, 0.0), velocity=(0.1, -0.2, 0.05)),
    ])
    query = DistanceQuery(chain, world, line_of_sight_radius=0.02, influence=math.inf)
    kinds = set()
    pin.seed(SEED)  # Pinocchio's own generator (randomConfiguration)
    for _ in range(5):
        q_robot = pin.randomConfiguration(chain.robot.model) if robot_name == "planar3" else (
            Q_LOOK_FORWARD + np.r_[rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.3, 0.3, 6)]
        )
        camera = chain.camera_pose(q_robot)
        offset = np.r_[1.5, 0.3, 0.0] if robot_name == "planar3" else np.r_[0.2, -0.1, 2.0]
        target = camera.act(offset)
        q = chain.configuration(q_robot, target[:2] if robot_name == "planar3" else target)
        for p in query.update(q, t=0.3):
            kinds.add((p.kind, p.obstacle_on_robot))
            if p.kind == "robot":
                joint = next(b.joint for b in query._bodies if b.shape.name == p.body)
                expected_obstacle = np.zeros((3, chain.model.nv))
                velocity = next(o.velocity for o in world if o.name == p.obstacle)
                expected_rate = -float(p.normal @ velocity)
            else:
                joint = query._los_joint[p.link]
                if p.obstacle_on_robot:
                    other = next(b.joint for b in query._bodies if b.shape.name == p.obstacle)
                    expected_obstacle = point_jacobian(query, other, p.point_obstacle)
                    expected_rate = 0.0
                else:
                    expected_obstacle = np.zeros((3, chain.model.nv))
                    velocity = next(o.velocity for o in world if o.name == p.obstacle)
                    expected_rate = -float(p.normal @ velocity)
            expected = point_jacobian(query, joint, p.point_body)
            if p.kind == "line_of_sight":  # the range column: how the segment's point moves with r
                los_range_column(query, p.link, p.point_body, p.normal, expected)
            np.testing.assert_allclose(p.jacobian, expected, rtol=0.0, atol=BATCHED_JACOBIAN_TOLERANCE)
            np.testing.assert_allclose(p.jacobian_obstacle, expected_obstacle, rtol=0.0, atol=BATCHED_JACOBIAN_TOLERANCE)
            np.testing.assert_allclose(p.distance_rate_row, p.normal @ (expected - expected_obstacle), rtol=0.0,
                                       atol=BATCHED_JACOBIAN_TOLERANCE)
            assert abs(p.obstacle_rate - expected_rate) <= BATCHED_JACOBIAN_TOLERANCE
            assert p.jacobian.shape == (3, chain.model.nv) and np.all(np.isfinite(p.jacobian))
    assert {("robot", False), ("line_of_sight", False), ("line_of_sight", True)} <= kinds, kinds


def test_line_of_sight_jacobian_is_a_point_on_the_link_plus_the_range_column(samm_chain):
    """Inside the segment, J_H is the material point's fixed after tilt, and its range column
    (lambda u, lambda the point's place on the segment) adds nothing to the row (v is normal to u)."""
    chain = samm_chain
    link = chain.links[0]
    q = chain.configuration(Q_LOOK_FORWARD, chain.camera_pose(Q_LOOK_FORWARD).act(np.array([0.1, 0.0, 2.0])))
    world = vlink.World([vlink.Sphere(0.1, position=(1.5, 0.25, 1.1))])
    query = DistanceQuery(chain, world, influence=math.inf, robot_pairs=False)
    (proximity,) = [p for p in query.update(q) if not p.obstacle_on_robot]
    assert proximity.kind == "line_of_sight" and proximity.link == 0 and proximity.body == "target"
    assert 0.0 < proximity.fraction < 1.0
    range_index = link.v_indices[-1]
    camera = chain.camera_pose(Q_LOOK_FORWARD).translation
    axis = (chain.target_position(q) - camera) / np.linalg.norm(chain.target_position(q) - camera)
    np.testing.assert_allclose(proximity.jacobian[:, range_index], proximity.fraction * axis, atol=1e-12)
    assert abs(proximity.distance_rate_row[range_index]) < 1e-12
    # The other columns: the material point fixed on the link after tilt, pin's frame Jacobian of that point.
    data = chain.model.createData()
    pin.computeJointJacobians(chain.model, data, q)
    tilt = link.joint_ids[1]
    offset = data.oMi[tilt].actInv(proximity.point_body)
    frame = pin.Frame("h", tilt, 0, pin.SE3(np.eye(3), offset), pin.FrameType.OP_FRAME)
    model = pin.Model(chain.model)
    frame_id = model.addFrame(frame)
    data = model.createData()
    expected = pin.computeFrameJacobian(model, data, q, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    others = [i for i in range(chain.model.nv) if i != range_index]
    np.testing.assert_allclose(proximity.jacobian[:, others], expected[:, others], atol=1e-12)
    assert np.all(expected[:, range_index] == 0.0)
    np.testing.assert_allclose(proximity.point_body - proximity.point_obstacle,
                               proximity.distance * proximity.normal, atol=1e-12)


# Where the obstacle lies, in the camera frame (target at (0.1, 0, 1.5)): beyond the target
# on the axis and off it (nearest point: the target's end, fraction 1), and beside the
# segment just before the end (fractions ~0.98, ~0.995).
TARGET_END_CASES = {
    "beyond": ([0.12, 0.0, 1.8], 1.0),
    "beyond_aside": ([0.3, 0.0, 1.6], 1.0),
    "near_end": ([0.35, 0.0, 1.45], None),
    "nearer_end": ([0.399, 0.0, 1.4725], None),
}


@pytest.mark.parametrize("radius", [0.0, 0.03])
@pytest.mark.parametrize("case", list(TARGET_END_CASES))
def test_line_of_sight_row_at_the_target_end_matches_finite_differences(samm_chain, case, radius):
    """The distance-rate row of a line-of-sight pair against central differences over every
    coordinate of the extended q (the range included), where the nearest point is the
    target's end (fraction 1) and just before it. At fraction 1, lengthening the segment
    moves its end: dL/dr = v^T u (-1 for an obstacle straight beyond the target)."""
    chain = samm_chain
    camera = chain.camera_pose(Q_LOOK_FORWARD)
    target = camera.act(np.array([0.1, 0.0, 1.5]))
    local, fraction = TARGET_END_CASES[case]
    world = vlink.World([vlink.Sphere(0.1, position=camera.act(np.array(local)), name="ball")])
    query = DistanceQuery(chain, world, influence=math.inf, robot_pairs=False, line_of_sight_radius=radius)
    q = chain.configuration(Q_LOOK_FORWARD, target)

    def pair(configuration):
        (found,) = [p for p in query.update(configuration) if not p.obstacle_on_robot]
        return found

    proximity = pair(q)
    row = proximity.distance_rate_row.copy()
    if fraction is None:
        assert 0.95 < proximity.fraction < 1.0
    else:
        assert proximity.fraction == pytest.approx(fraction, abs=1e-12)
    model = chain.model
    numeric = np.zeros(model.nv)
    for i in range(model.nv):
        step = np.zeros(model.nv)
        step[i] = FD_STEP
        numeric[i] = (pair(pin.integrate(model, q, step)).distance
                      - pair(pin.integrate(model, q, -step)).distance) / (2 * FD_STEP)
    np.testing.assert_allclose(row, numeric, atol=FD_TOL, rtol=0.0)
    range_index = chain.links[0].v_indices[-1]
    if case == "beyond":
        assert row[range_index] == pytest.approx(-1.0, abs=1e-6)
    if fraction is None:
        assert abs(row[range_index]) < 1e-9


def test_planar3_point_obstacle_closed_form(planar_chain):
    """H, L and J_H of the virtual link for a point obstacle: the segment hand -> target (eqs. 1, 2)."""
    chain = planar_chain
    l1, l2 = 0.5, 0.4
    rng = np.random.default_rng(SEED + 7)
    point_radius = 1e-4  # a sphere this small stands for the point; its radius is in the closed form
    checked = 0
    for _ in range(20):
        x_b, phi1, phi2 = rng.uniform(-0.5, 0.5), rng.uniform(-1.2, 1.2), rng.uniform(-1.5, 1.5)
        hand = np.array([x_b + l1 * np.cos(phi1) + l2 * np.cos(phi1 + phi2), l1 * np.sin(phi1) + l2 * np.sin(phi1 + phi2)])
        theta, r = rng.uniform(-0.8, 0.8), rng.uniform(1.0, 2.5)
        alpha = phi1 + phi2 + theta
        u = np.array([np.cos(alpha), np.sin(alpha)])
        target = hand + r * u
        s = rng.uniform(0.2, 0.8)
        normal_2d = np.array([-u[1], u[0]])
        point = hand + s * r * u + rng.choice([-1, 1]) * rng.uniform(0.05, 0.4) * normal_2d
        q = chain.configuration(np.array([x_b, phi1, phi2]), target)
        np.testing.assert_allclose(q[3:], [theta, r], atol=1e-12)
        world = vlink.World([vlink.Sphere(point_radius, position=(*point, 0.0), name="point")])
        query = DistanceQuery(chain, world, influence=math.inf, robot_pairs=False, exclude=["base", "link1"])
        (proximity,) = [p for p in query.update(q) if p.obstacle == "point"]
        # Closed form: the point's projection on the segment hand -> target.
        d = (point - hand) @ u  # distance of H from the camera along the link
        h = hand + d * u
        distance = np.linalg.norm(point - h) - point_radius
        np.testing.assert_allclose(proximity.point_body[:2], h, atol=ANALYTIC_TOL)
        assert proximity.distance == pytest.approx(distance, abs=ANALYTIC_TOL)
        assert proximity.fraction == pytest.approx(d / r, abs=1e-12)
        # dH/dPhi for H = hand(x_b, phi1, phi2) + d (cos alpha, sin alpha), d fixed on the link;
        # the range column: H keeps its place d / r on the segment, which r stretches.
        perpendicular = d * np.array([-np.sin(alpha), np.cos(alpha)])
        jacobian = np.zeros((3, 5))
        jacobian[:2, 0] = [1.0, 0.0]
        jacobian[:2, 1] = [-l1 * np.sin(phi1) - l2 * np.sin(phi1 + phi2), l1 * np.cos(phi1) + l2 * np.cos(phi1 + phi2)]
        jacobian[:2, 1] += perpendicular
        jacobian[:2, 2] = [-l2 * np.sin(phi1 + phi2), l2 * np.cos(phi1 + phi2)]
        jacobian[:2, 2] += perpendicular
        jacobian[:2, 3] = perpendicular
        jacobian[:2, 4] = (d / r) * u
        np.testing.assert_allclose(proximity.jacobian, jacobian, atol=JACOBIAN_TOL)
        v = (h - point) / np.linalg.norm(h - point)
        np.testing.assert_allclose(proximity.normal[:2], v, atol=ANALYTIC_TOL)
        checked += 1
    assert checked == 20


# -- self-occlusion -------------------------------------------------------------------------


def test_samm_arm_hides_the_target_and_camera_links_do_not_count(samm_chain):
    chain = samm_chain
    q_robot = Q_LOOK_FORWARD
    camera = chain.camera_pose(q_robot).translation
    data = chain.robot.model.createData()
    pin.forwardKinematics(chain.robot.model, data, q_robot)
    geometry = chain.collision_model.geometryObjects[chain.collision_model.getGeometryId("puma_link2_0")]
    upper_arm = (data.oMi[geometry.parentJoint] * geometry.placement).translation
    # The target beyond the upper arm, seen from the camera: the arm hides it.
    target = camera + 2.5 * (upper_arm - camera)
    q = chain.configuration(q_robot, target)
    assert vlink.is_occluded(chain, vlink.World(), q)
    assert vlink.line_of_sight_clearance(chain, vlink.World(), q) < 0.0
    query = DistanceQuery(chain, None, influence=0.2)
    blocking = [p.obstacle for p in query.update(q) if p.obstacle_on_robot and p.distance <= 0.0]
    assert "puma_link2_0" in blocking
    # The stereo head and the last link carry the camera: they never occlude.
    assert "stereo_head_0" not in query.occluders() and "puma_link6_0" not in query.occluders()
    # A target seen through the stereo head box (behind the camera, sideways): not occluded,
    # although the segment crosses the head.
    flange = chain.camera_pose(q_robot).rotation
    direction = flange @ np.array([0.07, 0.0, -0.03])
    target = camera + 1.5 * direction / np.linalg.norm(direction)
    q = chain.configuration(q_robot, target, pan_hint=0.0)
    head = chain.collision_model.geometryObjects[chain.collision_model.getGeometryId("stereo_head_0")]
    head_pose = data.oMi[head.parentJoint] * head.placement
    segment = coal.Capsule(0.0, 1.5)
    pose = pin.SE3(vlink.geometry.shapes.rotation_z_to(direction / np.linalg.norm(direction)), (camera + target) / 2)
    crossing = coal.distance(segment, coal.Transform3s(pose.rotation, pose.translation), head.geometry,
                             coal.Transform3s(head_pose.rotation, head_pose.translation), coal.DistanceRequest(),
                             coal.DistanceResult())
    assert crossing <= 0.0
    assert not vlink.is_occluded(chain, vlink.World(), q)
    # The user can extend the exclusions: the arm no longer hides the first target.
    q_hidden = chain.configuration(q_robot, camera + 2.5 * (upper_arm - camera))
    query = DistanceQuery(chain, None, exclude=["puma_link1", "puma_link2", "puma_link3", "puma_link4", "puma_link5", "base_link"])
    query.place(q_hidden)
    assert not query.is_occluded()


def test_is_occluded_works_as_the_cameras_occlusion_test(samm_chain):
    chain = samm_chain
    camera = chain.camera_pose(Q_LOOK_FORWARD)
    target = camera.act(np.array([0.0, 0.0, 2.0]))
    world = vlink.World([vlink.Sphere(0.2, position=camera.act(np.array([0.0, 0.0, 1.0])), name="ball")])
    sensor = vlink.SimulatedCamera(chain, occlusion=lambda q, link: vlink.is_occluded(chain, world, q, link=link))
    assert sensor.measure(Q_LOOK_FORWARD, target).status == "occluded"
    moved = vlink.World([vlink.Sphere(0.2, position=camera.act(np.array([0.6, 0.0, 1.0])))])
    sensor = vlink.SimulatedCamera(chain, occlusion=lambda q, link: vlink.is_occluded(chain, moved, q, link=link))
    assert sensor.measure(Q_LOOK_FORWARD, target).status == "ok"


# -- moving obstacles, caller's data, culling --------------------------------------------------


def test_moving_obstacle_rate_matches_finite_differences_in_time(samm_chain):
    chain = samm_chain
    q = chain.configuration(Q_LOOK_FORWARD, chain.camera_pose(Q_LOOK_FORWARD).act(np.array([0.0, 0.0, 2.0])))
    world = vlink.World([vlink.Box((0.2, 0.3, 0.4), position=(1.4, 0.4, 1.0), rpy=(0.1, 0.2, 0.3),
                                   velocity=(0.1, -0.3, 0.05), name="cart")])
    query = DistanceQuery(chain, world, influence=math.inf)
    at = {}
    for t in (1.0 - FD_STEP, 1.0, 1.0 + FD_STEP):
        at[t] = {(p.kind, p.body): p for p in query.update(q, t=t) if p.obstacle == "cart"}
    checked = 0
    for key, proximity in at[1.0].items():
        rate = (at[1.0 + FD_STEP][key].distance - at[1.0 - FD_STEP][key].distance) / (2 * FD_STEP)
        assert proximity.obstacle_rate == pytest.approx(rate, abs=FD_TOL)
        checked += 1
    assert checked > 5


def test_callers_data_gives_the_same_result(samm_chain):
    chain = samm_chain
    q = chain.configuration(Q_LOOK_FORWARD, chain.camera_pose(Q_LOOK_FORWARD).act(np.array([0.3, 0.0, 2.0])))
    world = vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.6, 0.2, 1.0))])
    query = DistanceQuery(chain, world, influence=1.0)
    alone = query.update(q)
    data = chain.model.createData()
    pin.computeJointJacobians(chain.model, data, q)
    shared = DistanceQuery(chain, world, influence=1.0).update(q, 0.0, data=data)
    assert [(p.kind, p.body, p.obstacle) for p in alone] == [(p.kind, p.body, p.obstacle) for p in shared]
    for a, b in zip(alone, shared):
        assert a.distance == b.distance
        np.testing.assert_array_equal(a.distance_rate_row, b.distance_rate_row)
    state = vlink.State(chain, distances=DistanceQuery(chain, world, influence=1.0))
    assert len(state.update(q).proximities) == len(alone)


def test_alternating_placements_give_what_a_fresh_query_gives(samm_chain):
    # The simulator shares one query between the camera and log (true q) and the
    # controller (measured q): placements at two q's in turn, some reused, must read
    # exactly as a query placed once at each.
    chain = samm_chain
    world = vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.6, 0.2, 1.0)), vlink.Sphere(0.1, position=(1.2, 0.3, 1.1))])
    camera = chain.camera_pose(Q_LOOK_FORWARD)
    q_true = chain.configuration(Q_LOOK_FORWARD, camera.act(np.array([0.3, 0.0, 2.0])))
    q_measured = chain.configuration(Q_LOOK_FORWARD, camera.act(np.array([0.32, 0.01, 1.95])))

    def reading(query, q, t):
        return (query.line_of_sight_clearance(), query.line_of_sight_clearance(robot=False), query.is_occluded(),
                query.robot_clearance())

    def fresh(q, t):
        query = DistanceQuery(chain, world, influence=1.0)
        proximities = query.update(q, t)
        return reading(query, q, t), [(p.body, p.obstacle, p.distance, p.distance_rate_row.tolist()) for p in proximities]

    shared = DistanceQuery(chain, world, influence=1.0)
    data = chain.model.createData()
    for t in (0.0, 0.0, 0.5):
        for _ in range(2):
            shared.place(q_true, t)
            assert reading(shared, q_true, t) == fresh(q_true, t)[0]
            pin.computeJointJacobians(chain.model, data, q_measured)
            proximities = shared.update(q_measured, t, data=data)
            assert [(p.body, p.obstacle, p.distance, p.distance_rate_row.tolist()) for p in proximities] == fresh(
                q_measured, t)[1]
            assert reading(shared, q_measured, t) == fresh(q_measured, t)[0]
            shared.place(q_true, t)  # the log, at the true q again
            assert reading(shared, q_true, t) == fresh(q_true, t)[0]
            assert shared.update(q_true, t) is not None  # Jacobians computed again for this q
            assert [(p.body, p.obstacle, p.distance, p.distance_rate_row.tolist()) for p in shared.proximities] == \
                fresh(q_true, t)[1]


def test_influence_culls_far_pairs_and_clearances_are_exact(samm_chain):
    chain = samm_chain
    q = chain.configuration(Q_LOOK_FORWARD, chain.camera_pose(Q_LOOK_FORWARD).act(np.array([0.0, 0.0, 2.0])))
    far = [vlink.Sphere(0.1, position=(30.0 + i, 30.0, 0.0)) for i in range(50)]
    near = vlink.Sphere(0.1, position=(1.2, 0.3, 1.1), name="near")
    query = DistanceQuery(chain, vlink.World([*far, near]), influence=0.5)
    proximities = query.update(q)
    assert proximities and all(p.distance < 0.5 for p in proximities)
    assert {p.obstacle for p in proximities if not p.obstacle_on_robot} == {"near"}
    everything = DistanceQuery(chain, vlink.World([*far, near]), influence=math.inf)
    everything.update(q)
    los = [p.distance for p in everything.proximities if p.kind == "line_of_sight"]
    robot = [p.distance for p in everything.proximities if p.kind == "robot"]
    assert query.line_of_sight_clearance() == pytest.approx(min(los), abs=1e-12)
    assert query.robot_clearance() == pytest.approx(min(robot), abs=1e-12)
    assert vlink.line_of_sight_clearance(chain, vlink.World(far), q) == pytest.approx(
        min(p.distance for p in everything.proximities if p.obstacle_on_robot), abs=1e-12)


# -- meshes ----------------------------------------------------------------------------------


def test_mesh_modes_bound_each_other_on_ur5():
    robot = vlink.load_robot("ur5")
    chain = vlink.attach_virtual_link(robot, "tool0")
    for geometry_object in robot.collision_model.geometryObjects:
        if isinstance(geometry_object.geometry, coal.BVHModelBase):
            vertices = np.asarray(geometry_object.geometry.vertices())
            radius, length, placement = fit_capsule(vertices)
            local = np.array([placement.actInv(v) for v in vertices])
            along = np.clip(local[:, 2], -length / 2, length / 2)
            gaps = np.linalg.norm(local - np.column_stack([np.zeros_like(along), np.zeros_like(along), along]), axis=1)
            assert gaps.max() <= radius + 1e-12
    rng = np.random.default_rng(SEED + 8)
    world = vlink.World([vlink.Sphere(0.05, position=rng.uniform(-0.6, 0.6, 3)) for _ in range(6)])
    q = chain.configuration(rng.uniform(-1, 1, robot.nq), [0.8, 0.3, 0.6])
    distances = {}
    for mode in ("capsules", "convex", "urdf"):
        query = DistanceQuery(chain, world, collision=mode, influence=math.inf, line_of_sight_pairs=False)
        distances[mode] = {(p.body, p.obstacle): p.distance for p in query.update(q)}
    for key, mesh_distance in distances["urdf"].items():
        # capsule contains the hull, which contains the mesh
        assert distances["capsules"][key] <= distances["convex"][key] + 1e-9 <= mesh_distance + 2e-9, key


# -- bad input ---------------------------------------------------------------------------------


def test_bad_query_input_is_typed(samm_chain):
    world = vlink.World([vlink.Sphere(0.1)])
    with pytest.raises(vlink.InvalidInput, match="'capsules', 'convex', 'urdf'"):
        DistanceQuery(samm_chain, world, collision="meshes")
    with pytest.raises(vlink.InvalidInput, match="line_of_sight_radius"):
        DistanceQuery(samm_chain, world, line_of_sight_radius=-0.1)
    with pytest.raises(vlink.InvalidInput, match="influence"):
        DistanceQuery(samm_chain, world, influence=0.0)
    with pytest.raises(vlink.NameNotFound, match="stereo_head"):
        DistanceQuery(samm_chain, world, exclude=["no_such_link"])
    with pytest.raises(vlink.InvalidInput, match="chain"):
        DistanceQuery(samm_chain.robot, world)
    query = DistanceQuery(samm_chain, world)
    with pytest.raises(vlink.InvalidInput):
        query.line_of_sight_clearance()  # nothing placed yet
    q = samm_chain.neutral()
    q[0] = np.nan
    with pytest.raises(vlink.InvalidInput, match="q"):
        query.update(q)
    with pytest.raises(vlink.InvalidInput, match="radius"):
        vlink.line_of_sight_clearance(samm_chain, world, samm_chain.neutral(), radius=-1.0)
    with pytest.raises(vlink.InvalidInput, match="kind"):
        query.closest("elbow")


# -- benchmark -----------------------------------------------------------------------------------


def test_distance_benchmark_runs_in_short_mode(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\n## other\n\nkept\n")
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "distance_scaling.py"), "--short", "--readme", str(readme)],
        capture_output=True, text=True, timeout=120, check=True,
    )
    assert "median" in done.stdout
    text = readme.read_text()
    assert "## Distance queries against the number of obstacles" in text and "kept" in text
    for count in (1, 4, 16, 64, 256, 1024):
        assert f"| {count} |" in text


def test_gjk_wrong_simplex_is_caught_box_vs_cylinder():
    """Regression: at these poses Coal's default GJK returned 3 mm for a box 133 mm away
    from a cylinder (witness points off the shapes); vlink must reject such answers."""
    import coal
    import pinocchio as pin

    from vlink.geometry.shapes import describe_shape
    from vlink.geometry.narrow_phase import pair_distance

    box_rotation = np.array(
        [
            [0.7971680640463746, 0.3253341870693374, 0.5086066696264301],
            [-0.4630711524871993, -0.2110833396882559, 0.8608187564407676],
            [0.3874121647531633, -0.9217382982332816, -0.01761602030204609],
        ]
    )
    box_pose = pin.SE3(box_rotation, np.array([1.7760248313975908, -0.30806176945656305, 1.0285327070647778]))
    box = describe_shape("head", coal.Box(0.16, 0.05, 0.03))
    cylinder = describe_shape("pillar", coal.Cylinder(0.12, 2.0))
    cylinder_pose = pin.SE3(np.eye(3), np.array([1.7, 0.0, 1.0]))
    distance = pair_distance(box, box_pose, cylinder, cylinder_pose)[0]
    # Brute force: the box's points are all within the cylinder's height, so the
    # distance is the least radial gap over the box (sampled densely on its surface).
    rng = np.random.default_rng(0)
    local = rng.uniform(-1.0, 1.0, (200000, 3)) * np.array([0.08, 0.025, 0.015])
    points = local @ box_rotation.T + box_pose.translation
    radial = np.hypot(points[:, 0] - 1.7, points[:, 1]) - 0.12
    assert distance == pytest.approx(radial.min(), abs=2e-3)
    assert distance > 0.1


def test_cylinder_side_in_closed_form_is_the_search_s_answer():
    """A segment's nearest point on a cylinder's side, in closed form, is where the bracketed
    search on the distance's derivative ends (to 1e-12), near the axis-parallel cut-off too."""
    from vlink.geometry.closed_forms import segment_solid
    from vlink.geometry.tolerances import REFINE_CONTACT

    rng = np.random.default_rng(SEED + 17)
    radius, half = 0.12, 1.0
    compared = {"steep": 0, "shallow": 0}
    for n in range(2000):
        if n % 2:  # 0.6 to 3 deg from the axis, nearest to the side at t0: the cut-off is ~0.6 deg
            angle, side = rng.uniform(0.0, 2 * np.pi), rng.uniform(0.2, 0.6)
            nearest = np.r_[side * np.cos(angle), side * np.sin(angle), rng.uniform(-0.8, 0.8)]
            across = rng.uniform(0.011, 0.05) * np.r_[-np.sin(angle), np.cos(angle), 0.0]
            direction = (across + np.r_[0.0, 0.0, 1.0]) * rng.uniform(0.5, 3.0)
            start = nearest - rng.uniform(0.1, 0.9) * direction
        else:
            start = rng.uniform(-1.5, 1.5, 3)
            direction = rng.normal(size=3)
            direction *= rng.uniform(0.5, 3.0) / np.linalg.norm(direction)
        closed = segment_solid(*start, *direction, False, radius, half, 0.0, True, REFINE_CONTACT)
        search = segment_solid(*start, *direction, False, radius, half, 0.0, False, REFINE_CONTACT)
        assert closed[0] == search[0]
        if not closed[0] or closed == search:
            continue
        assert closed[1] == pytest.approx(search[1], abs=1e-12)
        np.testing.assert_allclose(closed[2:5], search[2:5], rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(closed[5:8], search[5:8], rtol=0.0, atol=1e-12)
        compared["shallow" if n % 2 else "steep"] += 1
    # Enough cases compared (those where the two differ in some bit: 150 and 870 here, 151 and 871
    # when the closed forms were CPython; a search that lands on the closed form's bits is not counted).
    assert compared["steep"] > 140 and compared["shallow"] > 500, compared


def test_capsule_sphere_in_closed_form_is_coal_s_closed_form():
    """The compiled engine's capsule-vs-sphere (the segment's point nearest the centre) gives
    Coal's distance, witness points and normal (the reference's narrow phase) to 1e-12."""
    from vlink.geometry.narrow_phase import capsule_sphere, pair_distance
    from vlink.geometry.shapes import describe_shape

    rng = np.random.default_rng(SEED + 19)
    compared = 0
    for _ in range(400):
        radius, half, sphere_radius = rng.uniform(0.0, 0.1), rng.uniform(0.0, 1.0), rng.uniform(0.02, 0.3)
        capsule = describe_shape("capsule", coal.Capsule(radius, 2.0 * half))
        sphere = describe_shape("sphere", coal.Sphere(sphere_radius))
        pose_capsule, pose_sphere = random_pose(rng, 1.0), random_pose(rng, 1.0)
        found = capsule_sphere(radius, half, pose_capsule.homogeneous, sphere_radius, pose_sphere.homogeneous)
        if found is None:  # touching: Coal's signed depth is the engine's answer then
            continue
        distance, h, p, v = pair_distance(capsule, pose_capsule, sphere, pose_sphere)
        assert found[0] == pytest.approx(distance, abs=1e-12)
        np.testing.assert_allclose(found[1:4], h, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(found[4:7], p, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(found[7:10], v, rtol=0.0, atol=1e-12)
        compared += 1
    assert compared > 300
