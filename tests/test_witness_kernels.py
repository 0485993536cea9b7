"""The compiled checks of a Coal result (vlink.geometry.closed_forms.checked_pair) are narrow_phase.checked's.

Coal's answers for random pairs of robot shapes (box, cylinder, sphere, capsule, a mesh-like
"other") and obstacles, at random poses and distances, contact included, go through both:
the verdicts are the same, and so are the numbers, bit for bit (the operations are the same;
a cylinder's ``math.hypot`` may differ in the last bit, but it only feeds a comparison with the
tolerance). The same results with their witness points moved off the shapes, non-finite or
degenerate, are refused by both: every branch of the check is reached (counted).
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
from factories import rng_for

from vlink.geometry import closed_forms
from vlink.geometry.narrow_phase import COAL_CLOSED_FORMS, WITNESS_TOLERANCE, checked
from vlink.geometry.shapes import describe_shape


class Result:
    """A Coal result as ``checked`` reads it (nearest points, normal), for answers Coal does not give."""

    def __init__(self, point_a: np.ndarray, point_b: np.ndarray, normal: np.ndarray) -> None:
        self._points = (np.array(point_a, dtype=float), np.array(point_b, dtype=float))
        self.normal = np.array(normal, dtype=float)

    def getNearestPoint1(self) -> np.ndarray:
        return self._points[0].copy()

    def getNearestPoint2(self) -> np.ndarray:
        return self._points[1].copy()


def _geometry(rng: np.random.Generator, kind: str) -> coal.CollisionGeometry:
    size = rng.uniform(0.05, 0.6, 3)
    if kind == "box":
        return coal.Box(*(2.0 * size))
    if kind == "cylinder":
        return coal.Cylinder(size[0], 2.0 * size[1])
    if kind == "capsule":
        return coal.Capsule(size[0], 2.0 * size[1])
    if kind == "sphere":
        return coal.Sphere(size[0])
    return coal.Ellipsoid(*size)  # "other": not checked against its solid


def _pose(rng: np.random.Generator, spread: float) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-spread, spread, 3))


def _table(*rows: list[float]) -> np.ndarray:
    table = np.array(rows, dtype=float).reshape(len(rows), 4)
    table.setflags(write=False)
    return table


def _poses(*poses: pin.SE3) -> np.ndarray:
    stacked = np.array([pose.homogeneous for pose in poses]).reshape(len(poses), 4, 4)
    stacked.setflags(write=False)
    return stacked


def _compare(a, pose_a, b, pose_b, distance, result, counts) -> None:
    expected = checked(a, pose_a.rotation, pose_a.translation, b, pose_b.rotation, pose_b.translation, distance,
                       result)
    # The engine's tables: a few rows, the pair's anywhere in them.
    shapes_a = _table([0.0, 0.0, 0.0, 0.0], closed_forms.shape_row(a.kind, a.params))
    shapes_b = _table(closed_forms.shape_row(b.kind, b.params), [3.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0])
    poses_a, poses_b = _poses(pin.SE3.Identity(), pose_a), _poses(pose_b, pin.SE3.Identity())
    found = closed_forms.checked_pair(distance, result.getNearestPoint1(), result.getNearestPoint2(),
                                      result.normal, shapes_a, 1, poses_a, 1, shapes_b, 0, poses_b, 0,
                                      (a.kind, b.kind) in COAL_CLOSED_FORMS, WITNESS_TOLERANCE)
    assert found[0] == (expected is not None), (a.kind, b.kind, distance)
    if expected is None:
        counts["refused"] += 1
        return
    counts["accepted"] += 1
    value, point_a, point_b, normal = expected
    assert found[1] == value
    assert list(found[2:5]) == point_a.tolist() and list(found[5:8]) == point_b.tolist()
    assert list(found[8:11]) == (-normal).tolist()  # the engine's v, from b to a


KINDS = ("box", "cylinder", "sphere", "capsule", "other")


def test_checked_pair_is_narrow_phase_checked() -> None:
    rng = rng_for(1515)
    counts = {"accepted": 0, "refused": 0}
    request = coal.DistanceRequest()
    for case in range(600):
        kind_a, kind_b = KINDS[case % 5], KINDS[(case // 5) % 5]
        a = describe_shape("a", _geometry(rng, kind_a))
        b = describe_shape("b", _geometry(rng, kind_b))
        pose_a, pose_b = _pose(rng, 0.2), _pose(rng, float(rng.choice([0.3, 1.0, 3.0])))  # contact to far
        result = coal.DistanceResult()
        distance = coal.distance(a.geometry, coal.Transform3s(pose_a.rotation, pose_a.translation), b.geometry,
                                 coal.Transform3s(pose_b.rotation, pose_b.translation), request, result)
        _compare(a, pose_a, b, pose_b, distance, result, counts)
        point_a, point_b, normal = result.getNearestPoint1(), result.getNearestPoint2(), result.normal
        # Off the shapes: the far point moved along the normal by 1 mm beyond where it was, and the
        # distance made to match (a GJK stop on a wrong simplex), refused where the shape is checked.
        moved = point_b + 1e-3 * (point_b - point_a) / max(np.linalg.norm(point_b - point_a), 1e-12)
        _compare(a, pose_a, b, pose_b, float(np.linalg.norm(moved - point_a)), Result(point_a, moved, normal), counts)
        # Not finite; points as far apart as no distance; coincident points with no normal.
        _compare(a, pose_a, b, pose_b, math.nan, Result(point_a, point_b, normal), counts)
        _compare(a, pose_a, b, pose_b, distance + 1e-3, Result(point_a, point_b, normal), counts)
        _compare(a, pose_a, b, pose_b, 0.0, Result(point_a, point_a, np.zeros(3)), counts)
        _compare(a, pose_a, b, pose_b, -0.0, Result(point_a, point_a, normal), counts)
    assert counts["accepted"] > 600 and counts["refused"] > 1800, counts
