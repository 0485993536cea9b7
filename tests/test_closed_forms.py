"""The closed forms' kernels give the previous Python's numbers (vlink.geometry.closed_forms).

``closed_forms_reference`` is narrow_phase's Python before the kernels, verbatim. The
operations are the same, in the same order (no fastmath), so the answers agree to the last
bit but where a cylinder's ``math.hypot`` is libm's (numba) rather than CPython's: those may
differ in the last bit, which the search can carry to a few ulps of its answer. Every
answer is checked to ``TOLERANCE`` [m] (absolute: the numbers are of order 1 m), on random
poses of boxes, cylinders (side, caps, rims, near-axial segments) and spheres, at and away
from contact; most are bit for bit (counted).
"""

from __future__ import annotations

import closed_forms_reference as reference
import numpy as np
import pinocchio as pin

from vlink.geometry import closed_forms
from vlink.geometry.narrow_phase import capsule_solid, capsule_sphere
from vlink.geometry.tolerances import REFINE_CONTACT

TOLERANCE = 1e-12  # [m]


def random_pose(rng: np.random.Generator, spread: float) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-spread, spread, 3))


def near_axial_pose(rng: np.random.Generator) -> pin.SE3:
    """A capsule within a few degrees of a cylinder's axis at the origin, beside its side."""
    rotation = pin.exp3(np.r_[rng.uniform(-0.06, 0.06, 2), 0.0])
    return pin.SE3(rotation, np.r_[rng.uniform(0.15, 0.5), rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)])


def assert_same(found: tuple | None, expected: tuple | None) -> bool:
    """``found`` (the kernel's, through narrow_phase) is ``expected`` (the Python's) to TOLERANCE; True if bit for bit."""
    assert (found is None) == (expected is None)
    if found is None:
        return True
    np.testing.assert_allclose(found, expected, rtol=0.0, atol=TOLERANCE)
    return tuple(found) == tuple(expected)


def test_capsule_against_a_box_or_a_cylinder_is_the_python_closed_form() -> None:
    rng = np.random.default_rng(2026)
    counts = {"pairs": 0, "same": 0, "contact": 0}
    for n in range(3000):
        box = n % 3 == 0
        params = tuple(rng.uniform(0.02, 0.4, 3)) if box else (rng.uniform(0.02, 0.3), rng.uniform(0.05, 1.0))
        kind = "box" if box else "cylinder"
        radius, half = rng.uniform(0.0, 0.1), rng.uniform(0.0, 0.8)
        capsule = near_axial_pose(rng) if n % 5 == 4 and not box else random_pose(rng, 1.0)
        solid = pin.SE3.Identity() if n % 5 == 4 else random_pose(rng, 1.0)
        for lateral in (True, False):
            found = capsule_solid(radius, half, capsule.homogeneous, kind, params, solid.homogeneous, lateral)
            expected = reference.capsule_solid(radius, half, capsule.homogeneous.tolist(), kind, params,
                                               solid.homogeneous.tolist(), lateral)
            counts["pairs"] += 1
            counts["same"] += assert_same(found, expected)
            counts["contact"] += found is None
    assert counts["contact"] > 100 and counts["pairs"] - counts["contact"] > 4000, counts
    assert counts["same"] > 0.9 * counts["pairs"], counts


def test_a_segment_s_search_and_side_are_the_python_ones() -> None:
    rng = np.random.default_rng(7)
    for n in range(2000):
        box = n % 2 == 0
        params = tuple(rng.uniform(0.05, 0.5, 3)) if box else (rng.uniform(0.05, 0.3), rng.uniform(0.1, 1.0), 0.0)
        start, direction = rng.uniform(-1.5, 1.5, 3), rng.normal(size=3) * rng.uniform(0.1, 3.0)
        for lateral in (True, False):
            found = closed_forms.segment_solid(*start, *direction, box, *params, lateral, REFINE_CONTACT)
            expected = reference._segment_floats(*start, *direction, "box" if box else "cylinder",
                                                 params if box else params[:2], lateral)
            assert found[0] == (expected is not None)
            if expected is not None:
                np.testing.assert_allclose((found[1], *found[2:5], *found[5:8], found[8]),
                                           (expected[0], *expected[1], *expected[2], expected[3]), rtol=0.0,
                                           atol=TOLERANCE)


def test_capsule_against_a_sphere_is_the_python_closed_form_bit_for_bit() -> None:
    # No hypot here: the same operations give the same numbers.
    rng = np.random.default_rng(11)
    touching = 0
    for _ in range(1000):
        radius, half, sphere_radius = rng.uniform(0.0, 0.2), rng.uniform(0.0, 1.0), rng.uniform(0.02, 0.6)
        capsule, sphere = random_pose(rng, 1.0), random_pose(rng, 1.0)
        found = capsule_sphere(radius, half, capsule.homogeneous, sphere_radius, sphere.homogeneous)
        expected = reference.capsule_sphere(radius, half, capsule.homogeneous.tolist(), sphere_radius,
                                            sphere.homogeneous.tolist())
        assert found == expected
        touching += found is None
    assert 50 < touching < 950


def test_the_kernels_python_is_their_compiled_self() -> None:
    # The kernel's own source run as Python (py_func; the kernels it calls stay compiled).
    rng = np.random.default_rng(3)
    for _ in range(200):
        capsule, sphere = random_pose(rng, 1.0).homogeneous, random_pose(rng, 1.0).homogeneous
        args = (0.05, 0.3, capsule, 0.1, sphere, REFINE_CONTACT)
        assert closed_forms.capsule_sphere(*args) == closed_forms.capsule_sphere.py_func(*args)
        solid = (rng.uniform() < 0.5, *rng.uniform(0.05, 0.4, 3))
        args_solid = (0.05, 0.3, capsule, *solid, sphere, True, REFINE_CONTACT)
        found, expected = closed_forms.capsule_solid(*args_solid), closed_forms.capsule_solid.py_func(*args_solid)
        assert found[0] == expected[0]
        np.testing.assert_allclose(found[1:], expected[1:], rtol=0.0, atol=TOLERANCE)
