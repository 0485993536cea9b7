"""vlink on MuJoCo: a physics plant and a rendered camera for vlink's controllers.

- :class:`MujocoScene` (``scene``): the robot of a :class:`vlink.Chain`, a
  :class:`vlink.World`, a target sphere, a floor, lights and one camera per virtual link;
- :class:`MujocoPlant` (``plant``): servos tracking vlink's joint-velocity command;
- :class:`RenderedCamera` (``camera``): renders each camera and detects the target;
- :class:`BlobDetector` (``detector``): pure numpy colour-blob detector;
- :func:`build_mujoco_model` (``robot_model``): the robot alone (and static obstacles),
  e.g. for mink; :class:`JointMap` (``joints``): Pinocchio <-> MuJoCo coordinates by name.

This is the only part of vlink that imports ``mujoco``; ``import vlink`` never loads it.
Offscreen rendering needs an OpenGL context, chosen by the ``MUJOCO_GL`` environment
variable, which mujoco reads when it is first imported: when it is unset, this package
sets it before importing mujoco, to ``egl`` when the EGL library is found, else to
``osmesa`` when OSMesa is, else to ``egl`` (rendering then raises
:class:`RenderingUnavailable`). :data:`GL_CHOICE` records what was considered.
"""

from __future__ import annotations

import ctypes.util
import os
import sys


def _choose_gl() -> tuple[str, ...]:
    """Set MUJOCO_GL when unset; return the values considered, with why, for error messages."""
    if "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ:
        return ("(mujoco was imported before vlink.mujoco with MUJOCO_GL unset: its default, glfw)",)
    if os.environ.get("MUJOCO_GL"):
        return (f"{os.environ['MUJOCO_GL']} (set by the environment)",)
    notes = []
    for value, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = value
            notes.append(f"{value} (lib{library} found)")
            return tuple(notes)
        notes.append(f"{value} (lib{library} not found)")
    os.environ["MUJOCO_GL"] = "egl"
    return (*notes, "egl (chosen anyway)")


GL_CHOICE = _choose_gl()

from .camera import RenderedCamera  # noqa: E402
from .detector import BlobDetector, Detection  # noqa: E402
from .errors import JointKindMismatch, JointNotFound, MujocoModelError, RenderingUnavailable  # noqa: E402
from .joints import JointMap, JointPair  # noqa: E402
from .plant import MujocoPlant  # noqa: E402
from .render import RGBDRenderer  # noqa: E402
from .robot_model import build_mujoco_model  # noqa: E402
from .scene import MujocoScene  # noqa: E402
from .urdf import MujocoUrdf, inertia_problems, prepare_urdf  # noqa: E402

__all__ = [
    "BlobDetector",
    "build_mujoco_model",
    "Detection",
    "GL_CHOICE",
    "inertia_problems",
    "JointKindMismatch",
    "JointMap",
    "JointNotFound",
    "JointPair",
    "MujocoModelError",
    "MujocoPlant",
    "MujocoScene",
    "MujocoUrdf",
    "prepare_urdf",
    "RenderedCamera",
    "RenderingUnavailable",
    "RGBDRenderer",
]
