"""Errors of :mod:`vlink.mujoco`, all in vlink's error tree.

They subclass vlink's own errors (:class:`vlink.VlinkError`, :class:`vlink.ModelFileError`,
:class:`vlink.NameNotFound`) so a caller that handles vlink's errors handles these too,
and each carries what went wrong and what would have been accepted, as attributes.
"""

from __future__ import annotations

from collections.abc import Iterable

from vlink.exceptions import InvalidInput, ModelFileError, ModelMismatch, NameNotFound, VlinkError


class RenderingUnavailable(VlinkError, RuntimeError):
    """No offscreen OpenGL context can be made, so nothing can be rendered.

    Attributes:
        tried: The ``MUJOCO_GL`` values considered, in order, with why each was not used.
        reason: The error of the last attempt.
    """

    INSTALL_HINT = (
        "install the EGL libraries (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0) and use "
        "MUJOCO_GL=egl, or OSMesa (Debian: apt-get install libosmesa6) and use MUJOCO_GL=osmesa; "
        "MUJOCO_GL must be set before mujoco is first imported"
    )

    def __init__(self, tried: Iterable[str], reason: str) -> None:
        self.tried = tuple(tried)
        self.reason = reason
        super().__init__(
            f"no offscreen OpenGL context: MUJOCO_GL tried: {', '.join(self.tried) or '(none)'}; "
            f"last error: {reason}. To fix: {self.INSTALL_HINT}"
        )


class MujocoModelError(ModelFileError):
    """MuJoCo refuses a robot model; names the link (MuJoCo body) at fault when MuJoCo says it.

    Attributes:
        path: The URDF (or robot name) that was compiled.
        link: The link MuJoCo complained about, or ``""`` when it names none.
        reason: MuJoCo's message.
    """

    def __init__(self, path: str, link: str, reason: str) -> None:
        self.link = link
        where = f"link {link!r}: " if link else ""
        super().__init__(path, f"MuJoCo cannot load it: {where}{reason}")


class JointNotFound(NameNotFound, ModelMismatch):
    """A joint of the Pinocchio model has no MuJoCo joint of the same name (or the reverse).

    Also a :class:`vlink.ModelMismatch`: the two models are not of the same robot.
    """

    def __init__(self, name: str, available: Iterable[str], side: str = "MuJoCo model") -> None:
        super().__init__("joint", name, available, hint=f"the {side} has no joint of this name")


class JointKindMismatch(InvalidInput, ModelMismatch):
    """A joint is of another kind in MuJoCo than in Pinocchio (a hinge for a prismatic joint),
    or of a kind the joint map does not handle (free flyer, spherical, ...); names the joint.

    An :class:`vlink.InvalidInput` (``name``, ``value``, ``allowed``) and a :class:`vlink.ModelMismatch`.
    """
