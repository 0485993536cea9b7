"""Robot links that start a run inside an obstacle, said before the run rather than after it.

A link inside an obstacle at the first step is a scene to fix, not a controller's task: a
link that no joint moves (a fixed base's own link, or one only a locked joint would move)
can never leave it, so an obstacle-avoidance row of that pair is violated on every step.
Under ``hqp`` the damper's level is then infeasible on every step and its least violation
is what the QP asks for, which can mean joint rates at their limits for rows with little
authority over the pair (issue 17, item 6b); under ``paper`` and ``priority`` the rows
push for nothing. :func:`warn_if_in_contact` names the links and the obstacles.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np

# A point Jacobian whose robot columns are all below this [m/s per rad/s or m/s] does not move:
# the link hangs on the universe or on locked joints.
FIXED_JACOBIAN_TOL = 1e-12


class ContactAtStartWarning(UserWarning):
    """A robot link starts inside an obstacle (see :func:`warn_if_in_contact`)."""


class StartContact(NamedTuple):
    """One robot geometry inside one obstacle at the start."""

    body: str  # the robot geometry
    obstacle: str
    depth: float  # [m], > 0
    movable: bool  # whether any robot joint moves the geometry's nearest point


def robot_contacts(engine: Any, q: Any, t: float = 0.0) -> list[StartContact]:
    """Robot geometries inside world obstacles at ``q`` and time ``t`` [s], deepest first.

    Args:
        engine: A distance engine of the chain (:class:`vlink.DistanceQuery`,
            :class:`vlink.AppearingDistances`) that reports robot pairs.
        q: Extended configuration.
        t: Time [s] (moving and appearing obstacles).
    """
    robot_nv = engine.chain.robot_nv
    found = []
    for pair in engine.update(q, t):
        if pair.kind != "robot" or not pair.distance < 0.0:
            continue
        movable = bool(np.abs(np.asarray(pair.jacobian)[:, :robot_nv]).max(initial=0.0) > FIXED_JACOBIAN_TOL)
        found.append(StartContact(pair.body, pair.obstacle, -float(pair.distance), movable))
    return sorted(found, key=lambda contact: -contact.depth)


def warn_if_in_contact(engine: Any, q: Any, t: float = 0.0) -> list[StartContact]:
    """Warn (:class:`ContactAtStartWarning`) when robot links start inside obstacles, naming them.

    Returns the contacts (empty when none).
    """
    contacts = robot_contacts(engine, q, t)
    if contacts:
        listed = ", ".join(f"{c.body} in {c.obstacle!r} ({c.depth:.3g} m deep"
                           + ("" if c.movable else ", no joint moves it") + ")" for c in contacts)
        fixed = [c for c in contacts if not c.movable]
        consequence = (
            "no motion of the robot can take " + ", ".join(sorted({c.body for c in fixed}))
            + " out, so an obstacle-avoidance task on them cannot be met on any step"
            if fixed else "the obstacle-avoidance task starts violated")
        warnings.warn(
            f"the robot starts inside an obstacle: {listed}; {consequence}. Move the obstacle or the "
            "robot (robot.q0, robot.mobile_base).",
            ContactAtStartWarning,
            stacklevel=3,
        )
    return contacts
