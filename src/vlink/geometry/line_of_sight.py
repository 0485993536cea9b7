r"""One-call helpers: the clearance and occlusion of a line of sight, with a distance engine reused per (chain, world, radius)."""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.geometry_model_engine import GeometryModelQuery
from vlink.geometry.obstacles import World
from vlink.model.virtual_link import Chain
from vlink.validation import as_float

# Distance engines built by these helpers, per world (dropped with the world), so
# repeated calls on the same scene pay for the shapes once. A few per world: one per
# (chain, radius) in use.
_CACHE_SIZE = 8
_QUERIES: weakref.WeakKeyDictionary[World, list[tuple[Chain, float, DistanceQuery]]] = weakref.WeakKeyDictionary()


def _cached_query(chain: Chain, world: Any, radius: float) -> DistanceQuery:
    """A query for (chain, world, radius), reused across calls when ``world`` is a World."""
    if not isinstance(world, World):
        return GeometryModelQuery(chain, world, line_of_sight_radius=radius, robot_pairs=False)
    cache = _QUERIES.setdefault(world, [])
    for entry in cache:
        if entry[0] is chain and entry[1] == radius:
            return entry[2]
    query: DistanceQuery = GeometryModelQuery(chain, world, line_of_sight_radius=radius, robot_pairs=False)
    cache.append((chain, radius, query))
    del cache[:-_CACHE_SIZE]
    return query


def line_of_sight_clearance(
    chain: Chain, world: World | Sequence[Any] | None, q: Any, radius: float = 0.0, link: int | str = 0, t: float = 0.0
) -> float:
    """Signed distance [m] from a virtual link's line of sight to the nearest obstacle or robot link.

    The line of sight is the capsule of ``radius`` [m] from the camera to the target
    (the robot links that carry the camera excluded). ``<= 0`` when it is blocked;
    ``math.inf`` when there is nothing it could meet.

    Args:
        chain: The extended chain.
        world: The obstacles (a :class:`~vlink.World`, a sequence, or None).
        q: Extended configuration.
        radius: Radius of the line-of-sight capsule [m], default 0 (the segment).
        link: Index or name of the virtual link.
        t: Time [s] for moving obstacles.
    """
    query = _cached_query(chain, world, as_float("radius", radius, nonnegative=True))
    query.place(q, t)
    return query.line_of_sight_clearance(link)


def is_occluded(
    chain: Chain,
    world: World | Sequence[Any] | None,
    q: Any,
    link: int | str | None = None,
    radius: float = 0.0,
    t: float = 0.0,
) -> bool:
    """True when a line of sight (every link's, or the given one's) is blocked.

    Blocked: the capsule of ``radius`` [m] from the camera to the target touches or
    enters a world obstacle, or one of the robot's own links other than those that
    carry the camera. Usable as :class:`vlink.SimulatedCamera`'s occlusion test:
    ``lambda q, link: vlink.is_occluded(chain, world, q, link=link)``.
    """
    query = _cached_query(chain, world, as_float("radius", radius, nonnegative=True))
    query.place(q, t)
    return query.is_occluded(link)
