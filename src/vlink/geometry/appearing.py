r"""A world whose obstacles appear at given times, as one distance engine.

Holds one :class:`vlink.DistanceQuery` per set of present obstacles (built once) and
answers every call with the one of the time of the last :meth:`~AppearingDistances.update`
or :meth:`~AppearingDistances.place`, so the controller and the camera see only the
obstacles present then.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.geometry.close_pairs import ClosePairs
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.geometry_model_engine import GeometryModelQuery
from vlink.geometry.obstacles import World, as_world
from vlink.geometry.proximity import Proximity
from vlink.model.virtual_link import Chain
from vlink.exceptions import InvalidInput
from vlink.validation import as_float


class AppearingDistances:
    r"""Distance queries of a world whose obstacles appear at given times.

    Holds one :class:`vlink.DistanceQuery` per set of present obstacles and forwards
    every call to the one of the time of the last :meth:`update` or :meth:`place`
    (so ``is_occluded``, ``line_of_sight_clearance``, ``robot_clearance``,
    ``proximities`` see only the obstacles present then).

    Args:
        chain: The extended chain.
        world: Every obstacle (:class:`vlink.World` or a sequence).
        appear_times: One time [s] per obstacle, or ``None`` for "present from the
            start".
        engine: The class of each query: :class:`vlink.GeometryModelQuery` (``None``, the
            default: the compiled engine) or :class:`vlink.DistanceQuery` (the reference).
        **options: Passed to each query.

    Raises:
        InvalidInput: ``appear_times`` of the wrong length, negative or NaN.
    """

    def __init__(self, chain: Chain, world: Any, appear_times: Sequence[float | None],
                 engine: type[DistanceQuery] | None = None, **options: Any) -> None:
        self.world = as_world(world)
        self._nv = int(chain.model.nv)
        times = list(appear_times)
        if len(times) != len(self.world):
            raise InvalidInput("appear_times", times, f"one time [s] or None per obstacle ({len(self.world)})")
        self.appear_times = tuple(
            None if time is None else as_float(f"appear_times[{i}]", time, nonnegative=True)
            for i, time in enumerate(times)
        )
        starts = sorted({-math.inf} | {time for time in self.appear_times if time is not None})
        self._starts = starts
        self._queries = []
        for start in starts:
            present = [o for o, time in zip(self.world, self.appear_times) if time is None or time <= start]
            self._queries.append((engine or GeometryModelQuery)(chain, World(present) if present else None, **options))
        self._active = self._queries[0]

    def query_at(self, t: float) -> DistanceQuery:
        """The :class:`vlink.DistanceQuery` of the obstacles present at ``t`` [s]."""
        index = int(np.searchsorted(self._starts, float(t), side="right")) - 1
        return self._queries[max(index, 0)]

    def present(self, t: float) -> list[str]:
        """Names of the obstacles present at ``t`` [s]."""
        return [str(o.name) for o, time in zip(self.world, self.appear_times) if time is None or time <= t]

    def place(self, q: Any, t: float = 0.0, data: pin.Data | None = None, jacobians: bool = False) -> None:
        self._active = self.query_at(t)
        self._active.place(q, t, data, jacobians)

    def update(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> tuple[Proximity, ...]:
        self._active = self.query_at(t)
        return self._active.update(q, t, data)

    @property
    def proximities(self) -> tuple[Proximity, ...]:
        return self._active.proximities

    def refresh(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> ClosePairs:
        """:meth:`update`'s close pairs as arrays, their records when first read (the active set's
        ``refresh`` if its engine has one: :class:`vlink.GeometryModelQuery`)."""
        self._active = self.query_at(t)
        refresh = getattr(self._active, "refresh", None)
        if refresh is not None:
            return refresh(q, t, data)
        return ClosePairs.of_records(self._active.update(q, t, data), self._nv)

    # What a distance engine offers (vlink.geometry.DistanceEngine), at the active set.
    def line_of_sight_clearance(self, link: int | str = 0, obstacles: bool = True, robot: bool = True) -> float:
        return self._active.line_of_sight_clearance(link, obstacles=obstacles, robot=robot)

    def robot_clearance(self) -> float:
        return self._active.robot_clearance()

    def is_occluded(self, link: int | str | None = None) -> bool:
        return self._active.is_occluded(link)

    def blockers(self, link: int | str = 0) -> list[str]:
        return self._active.blockers(link)

    def closest(self, kind: str | None = None) -> Proximity | None:
        return self._active.closest(kind)

    def occluders(self, link: int | str = 0) -> list[str]:
        return self._active.occluders(link)

    def line_of_sight_excluded(self, link: int | str = 0) -> list[str]:
        return self._active.line_of_sight_excluded(link)

    @property
    def influence(self) -> float:
        """The influence distance [m] (the same for every set of obstacles)."""
        return self._active.influence

    @property
    def chain(self) -> Chain:
        return self._active.chain

    def __repr__(self) -> str:
        return f"AppearingDistances({len(self.world)} obstacles, appear_times={list(self.appear_times)})"
