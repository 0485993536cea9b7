r"""Distances and tolerances shared by the narrow phase and the distance engine."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

KINDS = ("robot", "line_of_sight")
DEFAULT_INFLUENCE = 0.5  # [m]
# Coal's GJK tolerance for pairs without a closed form [m].
GJK_TOLERANCE = 1e-12
# Below this distance [m] from the segment, the analytic refinement hands over to Coal (EPA).
REFINE_CONTACT = 1e-12
# The bounding-sphere cull keeps pairs whose lower bound is within this [m] beyond
# the influence distance (round-off of the bound never drops a reported pair).
CULL_MARGIN = 1e-9
# An AABB that is not finite (planes, half-spaces) gets this half-extent [m] (never culled).
HUGE_HALF_EXTENT = 1e300
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# eps_ijk: (w x a)_i = eps_ijk w_j a_k, for the point Jacobians of a whole stack at once.
LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


