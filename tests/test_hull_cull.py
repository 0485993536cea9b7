"""The compiled engine's capsule-hull cull (vlink.geometry.cull_kernels.near_pairs, its third test).

A cylinder or capsule lies inside the capsule of its radius and half-length, any other shape
inside its bounding sphere, so the distance between two hulls is a lower bound of the pair's:
- ``segment_gap`` is the distance between two segments (against a search over one parameter,
  and Coal's capsule-capsule closed form), nearly parallel, crossing and point segments included;
- the hull bound never exceeds Coal's distance, for every pair of primitive kinds at random poses;
- in a world of long slanted shapes the compiled engine evaluates fewer pairs than the reference
  (which has no such cull), every pair it leaves out is one the reference found beyond the
  influence distance, and the close pairs are the same.
"""

from __future__ import annotations

import math
import zlib

import coal
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.geometry import cull_kernels
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.geometry_model_engine import GeometryModelQuery
from vlink.geometry.narrow_phase import bounding_radius, pair_distance
from vlink.geometry.shapes import ShapeInfo

GAP_TOL = 1e-12
BOUND_TOL = 1e-9
SAMM_Q = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]


def _unit(rng: np.random.Generator) -> np.ndarray:
    axis = rng.normal(size=3)
    return axis / np.linalg.norm(axis)


def _frame(axis: np.ndarray, center: np.ndarray) -> coal.Transform3s:
    """A pose whose z axis is ``axis``, at ``center``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return coal.Transform3s(np.column_stack([x, np.cross(axis, x), axis]), center)


def _segment_cases(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, float, np.ndarray, float]]:
    """``(offset, a, a_half, b, b_half)``: random, parallel, anti-parallel, nearly parallel, crossing, points."""
    cases = []
    for _ in range(300):
        cases.append((rng.normal(size=3), _unit(rng), rng.uniform(0.0, 1.5), _unit(rng), rng.uniform(0.0, 1.5)))
    for _ in range(60):
        a = _unit(rng)
        tilt = 10.0 ** rng.uniform(-9, -3)
        b = a + tilt * _unit(rng)
        b /= np.linalg.norm(b)
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        cases.append((rng.normal(size=3), a, rng.uniform(0.1, 1.0), sign * (a if rng.uniform() < 0.5 else b),
                      rng.uniform(0.1, 1.0)))
    for _ in range(40):  # the segments cross (the middle of b on a): distance 0
        a, b = _unit(rng), _unit(rng)
        cases.append((rng.uniform(-0.5, 0.5) * a, a, 1.0, b, rng.uniform(0.0, 1.0)))
    cases.append((np.array([0.3, -0.2, 0.5]), np.array([0.0, 0.0, 1.0]), 0.0, np.array([1.0, 0.0, 0.0]), 0.0))
    return cases


def _segments_distance(offset: np.ndarray, a: np.ndarray, a_half: float, b: np.ndarray, b_half: float) -> float:
    """The segments' distance by another route: over s, a ternary search of the convex
    ``min_t |s a - offset - t b|`` (t's optimum clamped, exact), to the last bit."""
    def gap(s: float) -> float:
        t = min(max(s * float(a @ b) - float(b @ offset), -b_half), b_half)
        return float(np.linalg.norm(s * a - offset - t * b))

    low, high = -a_half, a_half
    for _ in range(200):
        left, right = low + (high - low) / 3.0, high - (high - low) / 3.0
        if gap(left) <= gap(right):
            high = right
        else:
            low = left
    return min(gap(low), gap(high), gap(0.5 * (low + high)))


def test_segment_gap_is_the_distance_between_the_segments() -> None:
    """Against a ternary search over one parameter (every case, nearly parallel ones included,
    where the usual clamp-twice sequence was 2e-8 above the minimum), and against Coal's
    capsule-capsule distance plus the two radii where the axes are not nearly parallel (Coal
    is off by up to 2e-8 there too)."""
    rng = np.random.default_rng(7)
    request, radius = coal.DistanceRequest(), 0.05
    for offset, a, a_half, b, b_half in _segment_cases(rng):
        gap = cull_kernels.segment_gap(*offset, *a, a_half, *b, b_half)
        assert gap == pytest.approx(_segments_distance(offset, a, a_half, b, b_half), abs=GAP_TOL)
        result = coal.DistanceResult()
        coal_distance = coal.distance(coal.Capsule(radius, 2.0 * a_half), _frame(a, np.zeros(3)),
                                      coal.Capsule(radius, 2.0 * b_half), _frame(b, offset), request, result)
        if coal_distance > 0.0 and 1.0 - float(a @ b) ** 2 > 1e-6:
            assert gap == pytest.approx(coal_distance + 2.0 * radius, abs=GAP_TOL)


def _shape(kind: str, rng: np.random.Generator) -> ShapeInfo:
    if kind == "cylinder":
        radius, half = rng.uniform(0.02, 0.3), rng.uniform(0.01, 1.0)
        return ShapeInfo(kind, coal.Cylinder(radius, 2.0 * half), kind, (radius, half), np.zeros(3), np.zeros(3))
    if kind == "capsule":
        radius, half = rng.uniform(0.02, 0.3), rng.uniform(0.0, 1.0)
        return ShapeInfo(kind, coal.Capsule(radius, 2.0 * half), kind, (radius, half), np.zeros(3), np.zeros(3))
    if kind == "sphere":
        radius = rng.uniform(0.02, 0.4)
        return ShapeInfo(kind, coal.Sphere(radius), kind, (radius,), np.zeros(3), np.full(3, radius))
    halves = rng.uniform(0.02, 0.6, 3)
    return ShapeInfo(kind, coal.Box(*(2.0 * halves)), kind, tuple(halves), np.zeros(3), halves)


@pytest.mark.parametrize("first", ["cylinder", "capsule", "sphere", "box"])
@pytest.mark.parametrize("second", ["cylinder", "capsule", "sphere", "box"])
def test_the_hull_bound_never_exceeds_the_distance(first: str, second: str) -> None:
    """Every shape inside its hull: the hulls' distance is at most the shapes' distance (at random
    poses, near and far, overlapping ones left out: a depth is no distance).

    The shapes' distance is the engines' narrow phase (``narrow_phase.pair_distance``: Coal with
    its witness points checked on their shapes, other settings where they are not). Coal alone at
    ``gjk_tolerance=1e-12`` returns, for about one cylinder pair in 40 000 here, a distance ~0.1 m
    short, its witness points off the cylinders (a hull bound above it is then no error).
    Seeded by the shapes' names (``hash`` of a str changes with every process)."""
    rng = np.random.default_rng(zlib.crc32(f"{first}-{second}".encode()))
    checked = 0
    for _ in range(600):
        a, b = _shape(first, rng), _shape(second, rng)
        pose_a = _frame(_unit(rng), np.zeros(3))
        pose_b = _frame(_unit(rng), rng.normal(scale=0.8, size=3))
        distance = pair_distance(a, pin.SE3(pose_a.getRotation(), pose_a.getTranslation()), b,
                                 pin.SE3(pose_b.getRotation(), pose_b.getTranslation()))[0]
        if distance <= 1e-6:
            continue
        a_half, a_radius = cull_kernels.hull(a.kind, a.params, bounding_radius(a))
        b_half, b_radius = cull_kernels.hull(b.kind, b.params, bounding_radius(b))
        offset = pose_b.getTranslation() - pose_a.getTranslation()
        gap = cull_kernels.segment_gap(*offset, *pose_a.getRotation()[:, 2], a_half, *pose_b.getRotation()[:, 2], b_half)
        assert gap - a_radius - b_radius <= distance + BOUND_TOL, (a.params, b.params)
        checked += 1
    assert checked > 200


def _slanted_world() -> vlink.World:
    """Long shapes at angles around samm's arm: their boxes and bounding spheres reach it, most of them do not."""
    return vlink.World([
        vlink.Cylinder(0.05, 2.4, position=(0.9, 0.5, 1.0), rpy=(0.8, 0.3, 0.0), name="slanted_pole"),
        vlink.Capsule(0.04, 2.0, position=(0.5, -0.8, 1.3), rpy=(0.0, 1.1, 0.6), name="slanted_pipe"),
        vlink.Cylinder(0.12, 2.0, position=(1.7, 0.0, 1.0), name="pillar"),
        vlink.Capsule(0.03, 1.6, position=(1.2, 0.9, 0.6), rpy=(1.3, 0.0, 0.9), name="rail"),
    ])


def test_slanted_long_shapes_are_culled_before_the_narrow_phase(samm_chain: vlink.Chain) -> None:
    """The compiled engine asks the narrow phase for fewer pairs than the reference; each pair it
    skips is one the reference found at or beyond the influence distance; the close pairs are the same."""
    influence = 0.4
    world = _slanted_world()
    reference = DistanceQuery(samm_chain, world, influence=influence, line_of_sight_radius=0.02, record_pairs=True)
    compiled = GeometryModelQuery(samm_chain, world, influence=influence, line_of_sight_radius=0.02,
                                  record_pairs=True)
    data = reference.model.createData()
    rng = np.random.default_rng(11)
    skipped = 0
    for _ in range(25):
        q_robot = SAMM_Q + rng.uniform(-0.5, 0.5, SAMM_Q.shape)
        camera = samm_chain.camera_pose(q_robot)
        q = samm_chain.configuration(q_robot, camera.act(np.r_[rng.uniform(-0.4, 0.4, 2), rng.uniform(0.8, 3.0)]))
        pin.computeJointJacobians(reference.model, data, q)
        reference.recorded_pairs.clear()
        compiled.recorded_pairs.clear()
        expected, found = reference.update(q, 0.0, data=data), compiled.update(q, 0.0, data=data)
        assert [(p.body, p.obstacle, p.link) for p in found] == [(p.body, p.obstacle, p.link) for p in expected]
        for a, b in zip(expected, found):
            assert b.distance == pytest.approx(a.distance, abs=1e-9)
        asked = {(pair.name_a, pair.name_b) for pair in compiled.recorded_pairs}
        evaluated = {(pair.name_a, pair.name_b): pair for pair in reference.recorded_pairs}
        assert asked <= set(evaluated)
        for name in set(evaluated) - asked:
            pair = evaluated[name]
            distance = coal.distance(pair.geometry_a, pair.pose_a, pair.geometry_b, pair.pose_b,
                                     coal.DistanceRequest(), coal.DistanceResult())
            assert distance >= influence - 1e-9, name
            skipped += 1
    assert skipped > 0  # the world is made so that the cull has work to do
    assert math.isfinite(compiled.robot_clearance())
