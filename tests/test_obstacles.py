"""Obstacles and World (issue 3): shapes, poses, plain data, bad input."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.geometry.obstacles import Obstacle

CUBE = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
# The cube's 12 triangles (outward orientation is not required).
CUBE_FACES = [
    (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
    (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
]


def test_shapes_kinds_and_coal_geometry():
    shapes = [
        (vlink.Sphere(0.1), "sphere", coal.Sphere),
        (vlink.Box((0.2, 0.4, 0.6)), "box", coal.Box),
        (vlink.Capsule(0.1, 0.5), "capsule", coal.Capsule),
        (vlink.Cylinder(0.1, 0.5), "cylinder", coal.Cylinder),
        (vlink.ConvexMesh(CUBE), "mesh", coal.ConvexBase),
    ]
    for obstacle, kind, geometry_type in shapes:
        assert obstacle.kind == kind
        assert isinstance(obstacle.make_shape(), geometry_type)
    box = vlink.Box((0.2, 0.4, 0.6)).make_shape()
    np.testing.assert_allclose(box.halfSide, [0.1, 0.2, 0.3])
    capsule = vlink.Capsule(0.1, 0.5).make_shape()
    assert capsule.halfLength == pytest.approx(0.25)  # length = segment between cap centres
    cylinder = vlink.Cylinder(0.1, 0.5).make_shape()
    assert cylinder.halfLength == pytest.approx(0.25)
    assert vlink.ConvexMesh(CUBE, CUBE_FACES).make_shape().num_points == 8


def test_pose_rotation_is_urdf_rpy_and_velocity_moves_position():
    rpy = (0.3, -0.2, 1.1)
    obstacle = vlink.Sphere(0.1, position=(1.0, 2.0, 3.0), rpy=rpy, velocity=(0.5, 0.0, -0.1))
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(obstacle.rotation, rz @ ry @ rx, atol=1e-15)
    pose = obstacle.pose_at(2.0)
    assert isinstance(pose, pin.SE3)
    np.testing.assert_allclose(pose.translation, [2.0, 2.0, 2.8])
    np.testing.assert_allclose(pose.rotation, obstacle.rotation)
    assert obstacle.moving and not vlink.Sphere(0.1).moving
    with pytest.raises(ValueError):
        obstacle.position[0] = 5.0  # frozen


def test_world_names_and_plain_data_round_trip():
    data = [
        {"shape": "cylinder", "radius": 0.12, "length": 2.0, "position": [1.6, 0, 1], "rpy": [0, 0.1, 0],
         "velocity": [0, 0.1, 0], "name": "pillar"},
        {"shape": "sphere", "radius": 0.1, "position": [1.0, 0.2, 1.0]},
        {"shape": "box", "size": [0.2, 0.3, 0.4]},
        {"shape": "capsule", "radius": 0.05, "length": 0.3},
        {"shape": "mesh", "vertices": CUBE.tolist(), "faces": [list(f) for f in CUBE_FACES]},
    ]
    world = vlink.World.from_data(data)
    assert len(world) == 5
    assert world.names == ["pillar", "obstacle_1", "obstacle_2", "obstacle_3", "obstacle_4"]
    assert world["pillar"].radius == 0.12
    again = vlink.World.from_data(world.to_data())
    assert again.to_data() == world.to_data()
    # An automatic name never collides with a given one.
    world = vlink.World([vlink.Sphere(0.1), vlink.Sphere(0.1, name="obstacle_0")])
    assert sorted(world.names) == ["obstacle_0", "obstacle_0_1"]
    with pytest.raises(vlink.NameNotFound, match="pillar"):
        vlink.World.from_data(data[:1])["nope"]


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"shape": "cone", "radius": 1.0}, "shape"),
        ({"radius": 1.0}, "shape"),
        ({"shape": "sphere", "radius": -0.1}, "radius"),
        ({"shape": "sphere", "radius": 0.0}, "radius"),
        ({"shape": "capsule", "radius": 0.1, "length": 0.0}, "length"),
        ({"shape": "cylinder", "radius": 0.1, "length": -1.0}, "length"),
        ({"shape": "cylinder", "radius": 0.1}, "length"),
        ({"shape": "box", "size": [0.1, 0.0, 0.1]}, "size"),
        ({"shape": "box", "size": [0.1, 0.1]}, "size"),
        ({"shape": "sphere", "radius": 0.1, "position": [0.0, float("nan"), 0.0]}, "position"),
        ({"shape": "sphere", "radius": 0.1, "rpy": [float("inf"), 0.0, 0.0]}, "rpy"),
        ({"shape": "sphere", "radius": 0.1, "velocity": [0.0, 0.0]}, "velocity"),
        ({"shape": "sphere", "radius": 0.1, "colour": "red"}, "key"),
        ({"shape": "sphere", "radius": 0.1, "name": ""}, "name"),
        ({"shape": "mesh", "vertices": []}, "vertices"),
        ({"shape": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}, "vertices"),
        ({"shape": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}, "vertices"),
        ({"shape": "mesh", "vertices": CUBE.tolist(), "faces": [[0, 1, 99]]}, "faces[0]"),
    ],
)
def test_bad_obstacle_data_is_a_typed_error_naming_the_key(data, key):
    with pytest.raises(vlink.InvalidInput) as raised:
        Obstacle.from_dict(data)
    assert raised.value.name == key
    assert raised.value.allowed
    with pytest.raises(vlink.InvalidInput) as raised:
        vlink.World.from_data([{"shape": "sphere", "radius": 0.1}, data])
    assert raised.value.name == f"obstacles[1].{key}"


def test_unknown_shape_lists_the_allowed_ones():
    with pytest.raises(vlink.InvalidInput, match="'sphere', 'box', 'capsule', 'cylinder', 'mesh'"):
        Obstacle.from_dict({"shape": "torus"})
    with pytest.raises(vlink.InvalidInput, match="'radius'"):
        Obstacle.from_dict({"shape": "sphere", "radius": 0.1, "size": 1.0})


def test_non_convex_mesh_is_rejected():
    # A cube with one top corner pushed down into the body: the top faces fold inwards.
    dented = CUBE.copy()
    dented[7] = [0.8, 0.8, 0.5]
    with pytest.raises(vlink.InvalidInput, match="convex") as raised:
        vlink.ConvexMesh(dented, CUBE_FACES)
    assert raised.value.name == "faces"
    # The same points as a point cloud are fine: their hull is the obstacle.
    assert vlink.ConvexMesh(dented).make_shape().num_points >= 4


def test_duplicate_names_and_non_obstacles():
    with pytest.raises(vlink.InvalidInput, match="'a'") as raised:
        vlink.World([vlink.Sphere(0.1, name="a"), vlink.Box((1, 1, 1), name="a")])
    assert raised.value.name == "name"
    with pytest.raises(vlink.InvalidInput):
        vlink.World([{"shape": "sphere", "radius": 0.1}])
    with pytest.raises(vlink.InvalidInput):
        vlink.World.from_data({"shape": "sphere", "radius": 0.1})
