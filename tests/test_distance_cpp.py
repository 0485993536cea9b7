"""The compiled distance engine (GeometryModelQuery) against the reference (DistanceQuery).

Seeded samm and planar3 states: the same close pairs in the same order (names, kinds,
link, on-robot flag), distances to 1e-9, rate rows to 1e-8, the same fraction along the
line of sight, the same clearances and occlusion answers; with line-of-sight radius 0
and > 0, moving obstacles, self-occlusion pairs. Then the rate rows against finite
differences over the extended q (the range column included), and whole bundled runs
giving the same logs. No test here asserts a time.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.geometry_model_engine import GeometryModelQuery
from vlink.geometry.tolerances import REFINE_CONTACT
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build

DISTANCE_TOL = 1e-9
ROW_TOL = 1e-8
CLEARANCE_TOL = 1e-9  # the clearances may pair a capsule with a box by Coal instead of the closed form
SAMM_Q = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]
FD_STEP, FD_TOL, KINK_TOL = 1e-6, 1e-5, 1e-4


def _samm_world(moving: bool) -> vlink.World:
    velocity = (0.0, 0.1, 0.05) if moving else (0.0, 0.0, 0.0)
    return vlink.World([
        vlink.Cylinder(0.12, 2.0, position=(1.7, 0.0, 1.0), name="pillar"),
        vlink.Sphere(0.1, position=(1.1, -0.35, 1.2), velocity=velocity, name="ball"),
        vlink.Box((0.3, 0.3, 0.3), position=(0.9, 0.2, 0.4), rpy=(0.1, 0.2, 0.3), velocity=velocity, name="crate"),
        vlink.Capsule(0.05, 0.4, position=(1.3, 0.0, 1.55), rpy=(0.0, 1.2, 0.0), name="pipe"),
        vlink.Sphere(0.2, position=(9.0, 4.0, 1.0), name="far"),
    ])


def _planar_world(moving: bool) -> vlink.World:
    velocity = (0.05, -0.1, 0.0) if moving else (0.0, 0.0, 0.0)
    return vlink.World([
        vlink.Sphere(0.1, position=(0.8, 0.9, 0.05), velocity=velocity),
        vlink.Box((0.3, 0.2, 0.4), position=(1.2, -0.6, 0.0), rpy=(0.0, 0.0, 0.4)),
        vlink.Cylinder(0.1, 1.0, position=(-0.4, 0.8, 0.0), rpy=(0.2, 0.0, 0.0), velocity=velocity),
        vlink.Capsule(0.08, 0.5, position=(1.6, 0.4, 0.1), rpy=(1.2, 0.3, 0.0)),
    ])


def _samm_states(chain: vlink.Chain, seed: int, count: int = 12) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q_robot = SAMM_Q + rng.uniform(-0.4, 0.4, SAMM_Q.shape)
        camera = chain.camera_pose(q_robot)
        target = camera.act(np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(0.5, 3.0)])
        states.append(chain.configuration(q_robot, target))
    return states


def _planar_states(chain: vlink.Chain, seed: int, count: int = 12) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q_robot = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0), rng.uniform(-1.5, 1.5)]
        camera = chain.camera_pose(q_robot)
        target = camera.act(np.r_[rng.uniform(0.3, 2.0), rng.uniform(-0.6, 0.6), 0.0])
        states.append(chain.configuration(q_robot, target[:2]))
    return states


def _key(p: vlink.Proximity) -> tuple[object, ...]:
    return (p.kind, p.body, p.obstacle, p.link, p.obstacle_on_robot)


def _assert_same(reference: DistanceQuery, compiled: GeometryModelQuery, states: list[np.ndarray]) -> int:
    data = reference.model.createData()
    compared = 0
    for n, q in enumerate(states):
        t = 0.25 * n
        pin.computeJointJacobians(reference.model, data, q)
        expected, found = reference.update(q, t, data=data), compiled.update(q, t, data=data)
        assert [_key(p) for p in found] == [_key(p) for p in expected]
        for a, b in zip(expected, found):
            assert abs(a.distance - b.distance) <= DISTANCE_TOL, _key(a)
            np.testing.assert_allclose(b.distance_rate_row, a.distance_rate_row, rtol=0.0, atol=ROW_TOL)
            np.testing.assert_allclose(b.normal, a.normal, rtol=0.0, atol=ROW_TOL)
            assert b.obstacle_rate == pytest.approx(a.obstacle_rate, abs=ROW_TOL)
            assert (a.fraction is None) == (b.fraction is None)
            if a.fraction is not None:
                assert b.fraction == pytest.approx(a.fraction, abs=DISTANCE_TOL)
            # The point Jacobians, built on first access, are the reference's.
            np.testing.assert_allclose(b.jacobian, a.jacobian, rtol=0.0, atol=ROW_TOL)
            np.testing.assert_allclose(b.jacobian_obstacle, a.jacobian_obstacle, rtol=0.0, atol=ROW_TOL)
            compared += 1
        for link in range(len(reference.chain.links)):
            for options in ({}, {"robot": False}, {"obstacles": False}):
                assert compiled.line_of_sight_clearance(link, **options) == pytest.approx(
                    reference.line_of_sight_clearance(link, **options), abs=CLEARANCE_TOL)
            assert compiled.is_occluded(link) == reference.is_occluded(link)
            assert compiled.blockers(link) == reference.blockers(link)
        if reference.robot_pairs:
            assert compiled.robot_clearance() == pytest.approx(reference.robot_clearance(), abs=CLEARANCE_TOL)
    return compared


@pytest.mark.parametrize("radius", [0.0, 0.03])
@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("influence", [0.4, math.inf])
def test_samm_pairs_match_the_reference(samm_chain, radius, moving, influence):
    world = _samm_world(moving)
    options = dict(line_of_sight_radius=radius, influence=influence)
    compared = _assert_same(DistanceQuery(samm_chain, world, **options), GeometryModelQuery(samm_chain, world, **options),
                            _samm_states(samm_chain, seed=11 + int(moving)))
    assert compared > (100 if influence == math.inf else 10)


@pytest.mark.parametrize("radius", [0.0, 0.03])
@pytest.mark.parametrize("moving", [False, True])
def test_planar3_pairs_match_the_reference(planar_chain, radius, moving):
    world = _planar_world(moving)
    options = dict(line_of_sight_radius=radius, influence=math.inf)
    compared = _assert_same(DistanceQuery(planar_chain, world, **options),
                            GeometryModelQuery(planar_chain, world, **options), _planar_states(planar_chain, seed=21))
    assert compared > 100


@pytest.mark.parametrize("collision", ["capsules", "convex"])
def test_self_occlusion_pairs_match_the_reference(samm_chain, collision):
    # No world: the line of sight against the robot's own shapes, with the camera's body excluded.
    options = dict(influence=math.inf, collision=collision, line_of_sight_radius=0.02)
    reference, compiled = DistanceQuery(samm_chain, None, **options), GeometryModelQuery(samm_chain, None, **options)
    assert compiled.line_of_sight_excluded() == reference.line_of_sight_excluded()
    assert compiled.occluders() == reference.occluders() and compiled.body_names == reference.body_names
    compared = _assert_same(reference, compiled, _samm_states(samm_chain, seed=31, count=6))
    assert compared > 0 and all(p.obstacle_on_robot for p in compiled.proximities)


def test_two_virtual_links_match_the_reference(samm):
    chain = vlink.attach_virtual_link(samm, "camera", kind="spatial", name="near")
    chain = vlink.attach_virtual_link(chain, "camera", kind="spatial", name="far")
    world = _samm_world(moving=False)
    rng = np.random.default_rng(41)
    states = []
    for _ in range(6):
        q_robot = SAMM_Q + rng.uniform(-0.3, 0.3, SAMM_Q.shape)
        camera = chain.camera_pose(q_robot)
        targets = [camera.act(np.r_[rng.uniform(-0.4, 0.4, 2), rng.uniform(0.5, 3.0)]) for _ in range(2)]
        states.append(chain.configuration(q_robot, targets))
    options = dict(influence=math.inf, line_of_sight_radius=0.01)
    compiled = GeometryModelQuery(chain, world, **options)
    assert _assert_same(DistanceQuery(chain, world, **options), compiled, states) > 0
    assert {p.link for p in compiled.proximities if p.kind == "line_of_sight"} == {0, 1}


def test_rows_match_finite_differences(samm_chain, planar_chain):
    """dL/dPhi of the compiled rows over the extended q, the line of sight's range column included."""
    compared = {"robot": 0, "line_of_sight": 0, "self": 0}
    rng = np.random.default_rng(51)
    for chain, world, states in ((samm_chain, _samm_world(False), _samm_states(samm_chain, 52, 4)),
                                 (planar_chain, _planar_world(False), _planar_states(planar_chain, 53, 4))):
        query = GeometryModelQuery(chain, world, line_of_sight_radius=0.03, influence=math.inf)
        model = chain.model
        for q in states:
            pairs = {_key(p): p for p in query.update(q)}
            for _ in range(2):
                delta = rng.normal(size=model.nv)
                delta /= np.linalg.norm(delta)
                plus = {_key(p): p for p in query.update(pin.integrate(model, q, FD_STEP * delta))}
                minus = {_key(p): p for p in query.update(pin.integrate(model, q, -FD_STEP * delta))}
                for key, p in pairs.items():
                    if p.distance < 1e-3 or key not in plus or key not in minus:
                        continue
                    forward = (plus[key].distance - p.distance) / FD_STEP
                    backward = (p.distance - minus[key].distance) / FD_STEP
                    if abs(forward - backward) > KINK_TOL:  # a kink (the nearest feature changes)
                        continue
                    central = (plus[key].distance - minus[key].distance) / (2 * FD_STEP)
                    assert p.distance_rate_row @ delta == pytest.approx(central, abs=FD_TOL), key
                    compared["self" if p.obstacle_on_robot else p.kind] += 1
    assert compared["robot"] > 20 and compared["line_of_sight"] > 5 and compared["self"] > 3, compared


def test_many_far_obstacles_give_the_pairs_of_the_near_ones(samm_chain):
    rng = np.random.default_rng(61)
    near = list(_samm_world(False))
    far = [vlink.Sphere(0.1, position=(d * math.cos(a), d * math.sin(a), 1.0), name=f"far{n}")
           for n, (a, d) in enumerate(zip(rng.uniform(0, 2 * math.pi, 200), rng.uniform(5.0, 20.0, 200)))]
    states = _samm_states(samm_chain, 62, 4)
    small = GeometryModelQuery(samm_chain, near, influence=0.5)
    large = GeometryModelQuery(samm_chain, near + far, influence=0.5)
    reference = DistanceQuery(samm_chain, near + far, influence=0.5)
    assert _assert_same(reference, large, states) > 0
    for q in states:
        assert [_key(p) for p in large.update(q)] == [_key(p) for p in small.update(q)]


def test_build_uses_the_compiled_engine():
    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.05))
    assert isinstance(built.controller.state.distances, GeometryModelQuery)
    assert isinstance(built.simulation.truth, GeometryModelQuery)


@pytest.mark.parametrize("name,method", [("samm-visibility", "hqp"), ("samm-visibility", "paper"),
                                         ("planar-visibility", "priority")])
def test_bundled_runs_give_the_reference_logs(name, method):
    scenario = bundled_scenario(name).with_overrides(duration=1.0)
    logs = [build(scenario, method, engine=engine).simulation.run() for engine in (DistanceQuery, GeometryModelQuery)]
    for key in ("command", "phi_dot", "los_clearance", "robot_clearance"):
        np.testing.assert_allclose(np.asarray(logs[1][key], dtype=float), np.asarray(logs[0][key], dtype=float),
                                   rtol=0.0, atol=1e-9, err_msg=key)
    for key in ("occluded", "self_occluded", "visible"):
        assert np.array_equal(np.asarray(logs[1][key]), np.asarray(logs[0][key])), key


def test_placements_kept_across_a_changed_radius_match_the_reference(samm_chain):
    """The compiled engine keeps its last two placements (q, t and the line-of-sight radius):
    a radius set between two placements at the same q, then set back, gives the reference's pairs."""
    world = _samm_world(moving=False)
    reference = DistanceQuery(samm_chain, world, influence=1.0)
    compiled = GeometryModelQuery(samm_chain, world, influence=1.0)
    states = _samm_states(samm_chain, seed=71, count=3)
    compared = 0
    for q in (states[0], states[1], states[0]):
        for radius in (0.3, 0.0, 0.3, 0.0):
            for query in (reference, compiled):
                query.line_of_sight_radius = radius
            compared += _assert_same(reference, compiled, [q])
    assert compared > 50


@pytest.mark.parametrize("robot_pairs,line_of_sight_pairs", [(False, True), (True, False)])
@pytest.mark.parametrize("far", [0, 100])
def test_pair_kinds_switched_off_match_the_reference(samm_chain, robot_pairs, line_of_sight_pairs, far):
    """Only robot or only line-of-sight pairs, in a small world and in a large one (the box stage)."""
    rng = np.random.default_rng(91)
    world = list(_samm_world(moving=True)) + [
        vlink.Sphere(0.1, position=(d * math.cos(a), d * math.sin(a), 1.0), name=f"far{n}")
        for n, (a, d) in enumerate(zip(rng.uniform(0, 2 * math.pi, far), rng.uniform(5.0, 20.0, far)))]
    options = dict(robot_pairs=robot_pairs, line_of_sight_pairs=line_of_sight_pairs, influence=0.6,
                   line_of_sight_radius=0.02)
    compiled = GeometryModelQuery(samm_chain, world, **options)
    assert _assert_same(DistanceQuery(samm_chain, world, **options), compiled, _samm_states(samm_chain, 92)) > 50
    kinds = {p.kind for p in compiled.proximities}
    assert kinds <= ({"robot"} if robot_pairs else set()) | ({"line_of_sight"} if line_of_sight_pairs else set())


def test_a_larger_influence_at_the_same_placement_finds_the_pairs_it_adds(samm_chain):
    """A large world's far obstacles are left out by the placement, against the influence it
    was made with: raised, placing the same q again must not reuse that placement."""
    chain = samm_chain
    rng = np.random.default_rng(5)
    obstacles = [vlink.Sphere(radius=0.1, position=[float(x), float(y), 1.0], name=f"s{k}")
                 for k, (x, y) in enumerate(rng.uniform(-6.0, 6.0, size=(64, 2)))]
    engine = GeometryModelQuery(chain, obstacles, influence=0.3)
    reference = DistanceQuery(chain, obstacles, influence=0.3)
    q = _samm_states(chain, seed=3, count=1)[0]
    engine.update(q)
    for influence in (0.3, 3.0):
        engine.influence = reference.influence = influence
        found = {(p.kind, p.body, p.obstacle) for p in engine.update(q)}
        expected = {(p.kind, p.body, p.obstacle) for p in reference.update(q)}
        assert found == expected, f"influence {influence}"
    assert len(found) > 20  # the wider influence does reach far obstacles


def test_a_proximity_made_without_point_jacobians_says_so_when_they_are_read():
    from vlink.geometry.proximity import Proximity

    pair = Proximity("robot", "link", "ball", None, 0.1, np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0]),
                     np.zeros(5), 0.0)
    with pytest.raises(vlink.InvalidInput, match="point_jacobians"):
        pair.jacobian


def test_the_engine_s_record_maker_gives_what_the_dataclass_constructor_gives():
    """made_proximity (the engine's, one per close pair and step) fills every field as Proximity(...) does."""
    import dataclasses

    from vlink.geometry.proximity import PointJacobians, Proximity, made_proximity

    values = ("line_of_sight", "camera_link", "pillar", 0, 0.25, np.array([1.0, 2.0, 3.0]), np.array([0.5, 2.0, 3.0]),
              np.array([1.0, 0.0, 0.0]), np.arange(5.0), -0.1, True, 0.4, PointJacobians(np.ones((3, 5))))
    made, built = made_proximity(*values), Proximity(*values)
    assert type(made) is Proximity
    for field, value in zip(dataclasses.fields(Proximity), values, strict=True):
        assert getattr(made, field.name) is value is getattr(built, field.name), field.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.distance = 1.0  # type: ignore[misc]


def _same_records(found, expected):
    assert [_key(p) for p in found] == [_key(p) for p in expected]
    for a, b in zip(expected, found):
        assert (a.distance, a.obstacle_rate, a.fraction) == (b.distance, b.obstacle_rate, b.fraction)
        for name in ("point_body", "point_obstacle", "normal", "distance_rate_row", "jacobian", "jacobian_obstacle"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)


@pytest.mark.parametrize("options", [dict(line_of_sight_radius=0.0, influence=math.inf),
                                     dict(line_of_sight_radius=0.03, influence=0.4),
                                     dict(line_of_sight_radius=0.02, influence=math.inf, collision="convex")])
def test_refresh_gives_the_records_arrays_and_the_records_when_read(samm_chain, options):
    """refresh's arrays are each record's numbers (ClosePairs.of_records of update's records, bit for bit),
    and its records, made when read, are update's."""
    from vlink.geometry.close_pairs import ClosePairs

    world = _samm_world(moving=True)
    lazy, eager = GeometryModelQuery(samm_chain, world, **options), GeometryModelQuery(samm_chain, world, **options)
    data = samm_chain.model.createData()
    counted = 0
    for n, q in enumerate(_samm_states(samm_chain, seed=51)):
        pin.computeJointJacobians(samm_chain.model, data, q)
        pairs, expected = lazy.refresh(q, 0.25 * n, data=data), eager.update(q, 0.25 * n, data=data)
        arrays = ClosePairs.of_records(expected, samm_chain.model.nv)
        np.testing.assert_array_equal(pairs.rows, arrays.rows)
        np.testing.assert_array_equal(pairs.values, arrays.values)
        assert not pairs.rows.flags.writeable and not pairs.values.flags.writeable
        _same_records(pairs.records(), expected)
        assert pairs.records() is pairs.records() and lazy.proximities is pairs.records()
        counted += len(pairs)
    assert counted > 20


def test_a_state_keeps_the_pairs_of_its_own_update(samm_chain):
    """The state's records are those of its update, made when first read, even after the engine moved on;
    an engine without refresh (the reference) gives the same arrays from its records."""
    world = _samm_world(moving=False)
    compiled = vlink.State(samm_chain, GeometryModelQuery(samm_chain, world, influence=math.inf))
    reference = vlink.State(samm_chain, DistanceQuery(samm_chain, world, influence=math.inf))
    first, second = _samm_states(samm_chain, seed=61, count=2)
    compiled.update(first)
    reference.update(first)
    assert reference.close_pairs is None and compiled.close_pairs is not None
    pairs = compiled.close_pairs
    expected = GeometryModelQuery(samm_chain, world, influence=math.inf).update(first, data=compiled.data)
    compiled.distances.refresh(second, data=compiled.data)  # the engine at another q: the state's pairs stay
    _same_records(compiled.proximities, expected)
    assert compiled.close_pairs is pairs and len(pairs) == len(expected) > 0
    # The reference's records and the compiled ones: the same pairs (test_samm_pairs_match_the_reference's tolerances).
    assert [_key(p) for p in reference.proximities] == [_key(p) for p in expected]


def test_a_data_of_another_model_is_refused_after_a_good_one(samm_chain, planar_chain):
    """place checks a given pin.Data once (its joint count is fixed): the same one again is not checked,
    and any other one is, so a Data of another model is still refused after a good one."""
    query = GeometryModelQuery(samm_chain, _samm_world(False))
    q = _samm_states(samm_chain, 3, count=1)[0]
    good = samm_chain.model.createData()
    pin.computeJointJacobians(samm_chain.model, good, q)
    query.update(q, data=good)
    query.update(q, data=good)
    with pytest.raises(vlink.ModelMismatch, match="does not belong"):
        query.update(q, data=planar_chain.model.createData())
    with pytest.raises(vlink.ModelMismatch, match="does not belong"):
        query.update(q, data="not a Data")


def test_the_closed_forms_of_an_update_in_one_call_are_each_pair_s(samm_chain, planar_chain):
    """refresh evaluates every closed-form pair of the cull in one kernel call (closed_forms.closed_pairs);
    each answer is _evaluate's for that pair alone, bit for bit (lines of sight, of radius 0 and > 0, against
    boxes, cylinders, spheres and the robot's shapes; the robot's boxes and cylinders against a capsule), and a
    pair in contact is left to Coal (found[i, 0] = 0)."""
    cases = [(samm_chain, _samm_world(moving), _samm_states(samm_chain, seed=31 + int(moving), count=8))
             for moving in (False, True)]
    cases.append((planar_chain, _planar_world(True), _planar_states(planar_chain, seed=33)))
    counts = {"closed": 0, "coal or contact": 0, "the column a capsule": 0}
    for chain, world, states in cases:
        for radius in (0.0, 0.03):
            query = GeometryModelQuery(chain, world, influence=math.inf, line_of_sight_radius=radius)
            for q in states:
                query.place(q, jacobians=True)
                placement = query._placement
                rows_, columns_ = np.nonzero(query._codes != 0)
                rows_, columns_ = np.ascontiguousarray(rows_, dtype=np.intp), np.ascontiguousarray(columns_, dtype=np.intp)
                found = np.empty((rows_.size, 11))
                query._closed_forms.closed_pairs(rows_, columns_, rows_.size, query._codes, len(query._bodies),
                                                 len(query._obstacles), placement.poses, placement.line_poses,
                                                 placement.obstacle_poses, query._row_capsules, placement.radius,
                                                 placement.half_lengths, query._row_solid_array,
                                                 query._column_solid_array, REFINE_CONTACT, found)
                for answer, row, column in zip(found.tolist(), rows_.tolist(), columns_.tolist()):
                    alone = query._evaluate(row, column)
                    if answer[0]:
                        counts["closed"] += 1
                        counts["the column a capsule"] += int(query._codes[row, column] < 0)
                        assert (answer[1], answer[2:5], answer[5:8], answer[8:11]) == (
                            alone[0], list(alone[1]), list(alone[2]), list(alone[3])), (row, column)
                    else:
                        counts["coal or contact"] += 1
    # samm's boxes and cylinders against the pipe (a capsule); a few pairs in contact.
    assert counts["closed"] > 200 and counts["the column a capsule"] > 0 and counts["coal or contact"] > 0, counts
