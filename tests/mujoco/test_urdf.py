"""Bundled URDFs have physical inertias and load in MuJoCo as they are; a bad one is a typed error."""

from __future__ import annotations

from pathlib import Path

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
import mujoco
import pytest

import vlink
from vlink.mujoco import MujocoModelError, MujocoScene, inertia_problems
from vlink.mujoco.urdf import BOUND_INERTIA, BOUND_MASS

BUNDLED = sorted((Path(vlink.__file__).parent / "urdf").glob("*.urdf"))


def test_bundled_urdfs_are_found():
    assert {path.stem for path in BUNDLED} >= {"planar3", "samm"}


@pytest.mark.parametrize("path", BUNDLED, ids=lambda path: path.stem)
def test_bundled_inertias_are_physical(path):
    assert inertia_problems(path) == []


@pytest.mark.parametrize("path", BUNDLED, ids=lambda path: path.stem)
def test_bundled_urdfs_load_in_mujoco_without_balanceinertia(path):
    text = path.read_text()
    start = text.index(">", text.index("<robot")) + 1
    extension = (f'<mujoco><compiler discardvisual="false" fusestatic="false" balanceinertia="false" '
                 f'boundmass="{BOUND_MASS}" boundinertia="{BOUND_INERTIA}"/></mujoco>')
    model = mujoco.MjSpec.from_string(text[:start] + extension + text[start:]).compile()
    assert model.nbody > 1


BAD_INERTIA_URDF = """<?xml version="1.0"?>
<robot name="bad">
  <link name="world"/>
  <joint name="j1" type="revolute">
    <parent link="world"/><child link="bad_link"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="bad_link">
    <inertial><mass value="10"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="to_eye" type="fixed"><parent link="bad_link"/><child link="eye"/><origin xyz="0.2 0 0"/></joint>
  <link name="eye"/>
</robot>
"""


def test_a_robot_mujoco_cannot_load_is_a_typed_error_naming_the_link(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(BAD_INERTIA_URDF)
    assert [link for link, _ in inertia_problems(path)] == ["bad_link"]
    chain = vlink.attach_virtual_link(vlink.load_robot(str(path)), "eye")  # Pinocchio takes it
    with pytest.raises(MujocoModelError) as error:
        MujocoScene(chain)
    assert error.value.link == "bad_link"
    assert "bad_link" in str(error.value) and "A + B >= C" in str(error.value)
    assert isinstance(error.value, vlink.ModelFileError)


def test_non_positive_definite_inertia_is_reported(tmp_path):
    path = tmp_path / "flat.urdf"
    path.write_text(BAD_INERTIA_URDF.replace('ixx="0.1"', 'ixx="-0.1"'))
    (link, why), = inertia_problems(path)
    assert link == "bad_link" and "positive definite" in why
