r"""Obstacles and the world that holds them.

Five convex shapes, each with a pose in the world and an optional constant linear
velocity (moving obstacles):

- :class:`Sphere` (``radius``),
- :class:`Box` (``size``: full extents along its local x, y, z),
- :class:`Capsule` (``radius``, ``length``: the segment between the cap centres,
  along the local z axis),
- :class:`Cylinder` (``radius``, ``length``: full length along the local z axis),
- :class:`ConvexMesh` (``vertices``, optional ``faces``: the convex hull of the
  vertices, computed by Coal).

Every obstacle has ``position`` [m], ``rpy`` [rad] (roll, pitch, yaw about the fixed
x, y, z axes, as in URDF: :math:`R = R_z(y) R_y(p) R_x(r)`), ``velocity`` [m/s]
(constant, the orientation does not change), and a ``name``. Obstacles are frozen:
:meth:`pose_at` gives the pose at time ``t``, :meth:`make_shape` a fresh Coal geometry
in the obstacle's own frame.

Plain data (scenario files) go through :meth:`Obstacle.from_dict` and
:meth:`World.from_data`::

    World.from_data([{"shape": "cylinder", "radius": 0.12, "length": 2.0,
                      "position": [1.6, 0, 1], "name": "pillar"}])
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import coal
import numpy as np
import pinocchio as pin

from vlink.vocabulary import SHAPE_KINDS as SHAPES
from vlink.exceptions import InvalidInput, NameNotFound
from vlink.validation import as_float, as_vector

COMMON_KEYS = ("shape", "position", "rpy", "velocity", "name")

# A face plane of a ConvexMesh may leave vertices on its outer side by at most this
# fraction of the mesh's size before the mesh is called non-convex.
CONVEXITY_TOLERANCE = 1e-9
# Vertices must span a volume: the smallest singular value of the centred vertices,
# relative to the largest, must exceed this.
FLATNESS_TOLERANCE = 1e-9


def _pose_fields(obstacle: Any) -> None:
    """Check and freeze ``position``, ``rpy``, ``velocity`` and ``name`` of an obstacle."""
    for key in ("position", "rpy", "velocity"):
        vector = as_vector(key, getattr(obstacle, key), 3)
        vector.setflags(write=False)
        object.__setattr__(obstacle, key, vector)
    name = obstacle.name
    if name is not None and (not isinstance(name, str) or not name):
        raise InvalidInput("name", name, "a non-empty string or None")


def _size(name: str, value: Any) -> float:
    return as_float(name, value, positive=True)


class Obstacle:
    """Behaviour shared by every obstacle shape (the dataclasses below hold the data)."""

    kind: ClassVar[str] = ""
    _size_keys: ClassVar[tuple[str, ...]] = ()
    position: np.ndarray
    rpy: np.ndarray
    velocity: np.ndarray
    name: str | None

    @property
    def rotation(self) -> np.ndarray:
        """Orientation in the world (3x3), from ``rpy`` (URDF convention)."""
        return pin.rpy.rpyToMatrix(*self.rpy)

    @property
    def moving(self) -> bool:
        """True when the velocity is not zero."""
        return bool(np.any(self.velocity != 0.0))

    def position_at(self, t: float = 0.0) -> np.ndarray:
        """Position [m] at time ``t`` [s]: ``position + velocity * t``."""
        return self.position + self.velocity * float(t)

    def pose_at(self, t: float = 0.0) -> pin.SE3:
        """Pose in the world at time ``t`` [s] (the orientation is constant)."""
        return pin.SE3(self.rotation, self.position_at(t))

    def make_shape(self) -> coal.CollisionGeometry:
        """A new Coal geometry of the obstacle, in its own frame."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Plain data that :meth:`from_dict` reads back."""
        data: dict[str, Any] = {"shape": self.kind}
        for key in self._size_keys:
            value = getattr(self, key)
            data[key] = value.tolist() if isinstance(value, np.ndarray) else value
        data["position"] = self.position.tolist()
        data["rpy"] = self.rpy.tolist()
        data["velocity"] = self.velocity.tolist()
        if self.name is not None:
            data["name"] = self.name
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Obstacle:
        """Build an obstacle from plain data: ``{"shape": "sphere", "radius": 0.1, ...}``.

        Called on :class:`Obstacle` it dispatches on ``"shape"``; called on a shape
        class, ``"shape"`` may be left out but must match when given.

        Raises:
            InvalidInput: not a mapping, unknown shape name, unknown or missing keys,
                or bad values (each error names the key and what is allowed).
        """
        if not isinstance(data, Mapping):
            raise InvalidInput("obstacle", data, "a mapping such as {'shape': 'sphere', 'radius': 0.1}")
        shape = data.get("shape", cls.kind or None)
        if shape not in _CLASSES:
            raise InvalidInput("shape", shape, "one of " + ", ".join(repr(s) for s in SHAPES))
        target = _CLASSES[shape]
        if cls is not Obstacle and target is not cls:
            raise InvalidInput("shape", shape, repr(cls.kind))
        allowed = COMMON_KEYS + target._size_keys
        for key in data:
            if key not in allowed:
                raise InvalidInput(
                    "key", key, f"one of {', '.join(repr(k) for k in allowed)} for a {shape!r} obstacle"
                )
        required = target._size_keys if shape != "mesh" else ("vertices",)
        for key in required:
            if key not in data:
                raise InvalidInput(key, None, f"a value: {shape!r} obstacles need {', '.join(repr(k) for k in required)}")
        kwargs = {key: value for key, value in data.items() if key != "shape"}
        return target(**kwargs)


@dataclass(frozen=True, eq=False)
class Sphere(Obstacle):
    """A sphere of ``radius`` [m] centred at ``position``."""

    radius: float
    position: Any = (0.0, 0.0, 0.0)
    rpy: Any = (0.0, 0.0, 0.0)
    velocity: Any = (0.0, 0.0, 0.0)
    name: str | None = None

    kind: ClassVar[str] = "sphere"
    _size_keys: ClassVar[tuple[str, ...]] = ("radius",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _size("radius", self.radius))
        _pose_fields(self)

    def make_shape(self) -> coal.Sphere:
        return coal.Sphere(self.radius)


@dataclass(frozen=True, eq=False)
class Box(Obstacle):
    """A box of full extents ``size`` = (x, y, z) [m] along its local axes, centred at ``position``."""

    size: Any
    position: Any = (0.0, 0.0, 0.0)
    rpy: Any = (0.0, 0.0, 0.0)
    velocity: Any = (0.0, 0.0, 0.0)
    name: str | None = None

    kind: ClassVar[str] = "box"
    _size_keys: ClassVar[tuple[str, ...]] = ("size",)

    def __post_init__(self) -> None:
        size = as_vector("size", self.size, 3)
        if np.any(size <= 0.0):
            raise InvalidInput("size", self.size, "three full extents (x, y, z) > 0 [m]")
        size.setflags(write=False)
        object.__setattr__(self, "size", size)
        _pose_fields(self)

    def make_shape(self) -> coal.Box:
        return coal.Box(*self.size)


@dataclass(frozen=True, eq=False)
class _AxialSolid(Obstacle):
    """A solid of revolution about its local z axis, sized by ``radius`` and ``length`` [m]."""

    radius: float
    length: float
    position: Any = (0.0, 0.0, 0.0)
    rpy: Any = (0.0, 0.0, 0.0)
    velocity: Any = (0.0, 0.0, 0.0)
    name: str | None = None

    _size_keys: ClassVar[tuple[str, ...]] = ("radius", "length")

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _size("radius", self.radius))
        object.__setattr__(self, "length", _size("length", self.length))
        _pose_fields(self)


@dataclass(frozen=True, eq=False)
class Capsule(_AxialSolid):
    """A capsule: the points within ``radius`` [m] of a segment of ``length`` [m] along local z.

    ``length`` is the distance between the centres of the two hemispherical caps
    (the total extent along z is ``length + 2 radius``).
    """

    kind: ClassVar[str] = "capsule"

    def make_shape(self) -> coal.Capsule:
        return coal.Capsule(self.radius, self.length)


@dataclass(frozen=True, eq=False)
class Cylinder(_AxialSolid):
    """A solid cylinder of ``radius`` [m] and full ``length`` [m] along local z, centred at ``position``."""

    kind: ClassVar[str] = "cylinder"

    def make_shape(self) -> coal.Cylinder:
        return coal.Cylinder(self.radius, self.length)


@dataclass(frozen=True, eq=False)
class ConvexMesh(Obstacle):
    """A convex polyhedron: the convex hull of ``vertices`` [m] (N x 3, in the obstacle's frame).

    ``faces`` (optional, M x k vertex indices, k >= 3) describe the input surface;
    when given, the surface must be convex: every vertex on the inner side of every
    face's plane, to :data:`CONVEXITY_TOLERANCE` times the mesh's size. Without
    faces the vertices are a point cloud and their hull is the obstacle. The hull
    is computed by Coal (qhull).

    Raises:
        InvalidInput: no vertices, fewer than 4, vertices that do not span a volume
            (flat or collinear), bad face indices, or a non-convex surface.
    """

    vertices: Any
    faces: Any = None
    position: Any = (0.0, 0.0, 0.0)
    rpy: Any = (0.0, 0.0, 0.0)
    velocity: Any = (0.0, 0.0, 0.0)
    name: str | None = None

    kind: ClassVar[str] = "mesh"
    _size_keys: ClassVar[tuple[str, ...]] = ("vertices", "faces")

    def __post_init__(self) -> None:
        try:
            vertices = np.asarray(self.vertices, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput("vertices", self.vertices, "an N x 3 array of points [m]") from None
        if vertices.size == 0:
            raise InvalidInput("vertices", self.vertices, "at least 4 points spanning a volume", "the mesh is empty")
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise InvalidInput("vertices", f"array of shape {vertices.shape}", "an N x 3 array of points [m]")
        if not np.all(np.isfinite(vertices)):
            raise InvalidInput("vertices", "array with NaN/inf", "finite numbers")
        if vertices.shape[0] < 4:
            raise InvalidInput("vertices", vertices.tolist(), "at least 4 points spanning a volume")
        centred = vertices - vertices.mean(axis=0)
        singular = np.linalg.svd(centred, compute_uv=False)
        if singular[0] == 0.0 or singular[-1] <= FLATNESS_TOLERANCE * singular[0]:
            raise InvalidInput(
                "vertices", f"{vertices.shape[0]} points", "points spanning a volume", "they are flat, collinear or equal"
            )
        vertices = vertices.copy()
        vertices.setflags(write=False)
        object.__setattr__(self, "vertices", vertices)
        if self.faces is not None:
            object.__setattr__(self, "faces", _check_faces(vertices, self.faces))
        _pose_fields(self)

    def make_shape(self) -> coal.ConvexBase:
        points = coal.StdVec_Vec3s()
        for vertex in self.vertices:
            points.append(np.array(vertex))
        try:
            return coal.Convex.convexHull(points, True, None)
        except Exception as error:  # noqa: BLE001 - Coal raises its own types
            raise InvalidInput("vertices", f"{len(self.vertices)} points", "points whose hull Coal can build") from error

    def to_dict(self) -> dict[str, Any]:
        data = super().to_dict()
        if self.faces is None:
            del data["faces"]
        else:
            data["faces"] = [list(face) for face in self.faces]
        return data


def _check_faces(vertices: np.ndarray, faces: Any) -> tuple[tuple[int, ...], ...]:
    """Check face indices and convexity; return faces as tuples of ints."""
    try:
        rows = [tuple(int(index) for index in face) for face in faces]
    except (TypeError, ValueError):
        raise InvalidInput("faces", faces, "a sequence of faces, each a sequence of >= 3 vertex indices") from None
    if not rows:
        raise InvalidInput("faces", faces, "None, or at least 4 faces", "the mesh has no faces")
    count = vertices.shape[0]
    scale = float(np.max(np.ptp(vertices, axis=0)))
    for number, face in enumerate(rows):
        if len(face) < 3 or any(not 0 <= index < count for index in face):
            raise InvalidInput(f"faces[{number}]", list(face), f">= 3 vertex indices in [0, {count - 1}]")
        a, b, c = (vertices[index] for index in face[:3])
        normal = np.cross(b - a, c - a)
        norm = float(np.linalg.norm(normal))
        if norm <= FLATNESS_TOLERANCE * scale * scale:
            raise InvalidInput(f"faces[{number}]", list(face), "a face whose first three vertices are not collinear")
        heights = (vertices - a) @ (normal / norm)
        tolerance = CONVEXITY_TOLERANCE * scale
        if heights.max() > tolerance and heights.min() < -tolerance:
            raise InvalidInput(
                "faces",
                f"{len(rows)} faces on {count} vertices",
                "a convex surface (every vertex on one side of every face)",
                f"vertices lie on both sides of face {number} by up to {max(heights.max(), -heights.min()):.3g} m;"
                " split a non-convex mesh into convex pieces",
            )
    return tuple(rows)


_CLASSES: dict[str, type[Obstacle]] = {
    "sphere": Sphere,
    "box": Box,
    "capsule": Capsule,
    "cylinder": Cylinder,
    "mesh": ConvexMesh,
}


class World:
    """The obstacles of a scene.

    Args:
        obstacles: :class:`Sphere`, :class:`Box`, :class:`Capsule`,
            :class:`Cylinder` or :class:`ConvexMesh` objects. Unnamed ones are
            named ``obstacle_0``, ``obstacle_1``, ... after their index (skipping
            names already taken).

    Raises:
        InvalidInput: an item that is not an obstacle, or two obstacles with the
            same name.
    """

    def __init__(self, obstacles: Iterable[Obstacle] = ()) -> None:
        if isinstance(obstacles, (Obstacle, Mapping, str)):
            raise InvalidInput("obstacles", obstacles, "a sequence of obstacles")
        items = list(obstacles)
        for index, obstacle in enumerate(items):
            if not isinstance(obstacle, Obstacle):
                raise InvalidInput(
                    f"obstacles[{index}]", obstacle, "a vlink Sphere, Box, Capsule, Cylinder or ConvexMesh"
                )
        given = [obstacle.name for obstacle in items if obstacle.name is not None]
        seen: set[str] = set()
        for name in given:
            if name in seen:
                raise InvalidInput("name", name, "a name not used by another obstacle of the world", "duplicate name")
            seen.add(name)
        named = []
        for index, obstacle in enumerate(items):
            if obstacle.name is None:
                candidate, suffix = f"obstacle_{index}", 1
                while candidate in seen:
                    candidate, suffix = f"obstacle_{index}_{suffix}", suffix + 1
                seen.add(candidate)
                obstacle = replace(obstacle, name=candidate)  # type: ignore[type-var]  # every kind is a dataclass
            named.append(obstacle)
        self._obstacles: tuple[Obstacle, ...] = tuple(named)
        self._index = {obstacle.name: i for i, obstacle in enumerate(self._obstacles)}

    @classmethod
    def from_data(cls, data: Iterable[Mapping[str, Any]]) -> World:
        """A world from plain data, one mapping per obstacle (see :meth:`Obstacle.from_dict`)."""
        if isinstance(data, (Mapping, str)) or not isinstance(data, Iterable):
            raise InvalidInput("obstacles", data, "a list of mappings, one per obstacle")
        obstacles = []
        for index, item in enumerate(data):
            try:
                obstacles.append(Obstacle.from_dict(item))
            except InvalidInput as error:
                raise InvalidInput(
                    f"obstacles[{index}].{error.name}", error.value, error.allowed
                ) from error
        return cls(obstacles)

    def to_data(self) -> list[dict[str, Any]]:
        """Plain data that :meth:`from_data` reads back."""
        return [obstacle.to_dict() for obstacle in self._obstacles]

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles, in order, every one named."""
        return self._obstacles

    @property
    def names(self) -> list[str]:
        """The obstacles' names, in order."""
        return [str(obstacle.name) for obstacle in self._obstacles]

    def __getitem__(self, key: int | str) -> Obstacle:
        if isinstance(key, str):
            if key not in self._index:
                raise NameNotFound("obstacle", key, self.names)
            return self._obstacles[self._index[key]]
        return self._obstacles[key]

    def __len__(self) -> int:
        return len(self._obstacles)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(self._obstacles)

    def __repr__(self) -> str:
        return f"World({len(self)} obstacles: {', '.join(self.names[:8])}{', ...' if len(self) > 8 else ''})"


def as_world(value: World | Sequence[Obstacle] | None) -> World:
    """``value`` as a :class:`World` (``None`` is the empty world)."""
    if value is None:
        return World()
    if isinstance(value, World):
        return value
    return World(value)
