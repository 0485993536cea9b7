"""The names vlink's parts agree on, each list defined here once.

The CLI's choices, the scenario schema, the reference page, the registries and the
error messages all import these tuples, so a new method, task type or shape kind is
added in one place (and in the registry that maps the name to its implementation).
"""

from __future__ import annotations

# Control methods (docs/design.md section 3): the paper's closed-form law of eq. (20),
# the recursive task-priority law, and the lexicographic hierarchical QP.
METHODS = ("paper", "priority", "hqp")
# The hqp backend of a control loop (Controller, make_solver("hqp"), a scenario's solver.backend):
# DAQP's native hierarchy, certified against the cascade's optimality conditions, the ProxSuite
# cascade where the certificate fails; over a whole samm-visibility run the fastest backend that
# gives the cascade's answers (benchmarks/hqp_backends.py, docs/design.md section 3).
DEFAULT_HQP_BACKEND = "daqp"

# The kinds of virtual link: bearing (pan, tilt) and range in space; (theta, range) planar.
CHAIN_KINDS = ("spatial", "planar")
# The pseudo-joints of each kind of virtual link, in the order of the chain's q.
# The planar range coordinate is called ``range`` like the spatial one (the paper's r).
COORDINATES = {"spatial": ("pan", "tilt", "range"), "planar": ("theta", "range")}

# A robot's base: fixed to the world, or an omnidirectional planar base (x, y, yaw).
MOBILE_BASES = ("none", "omni")

# Task types a scenario's [[tasks]] can name (vlink.tasks.TASK_TYPES maps each to a class).
TASK_TYPES = (
    "closure",
    "tracking",
    "relative_pose",
    "visibility",
    "obstacle_avoidance",
    "joint_limits",
    "posture",
    "manipulability",
    "search",
)

# How a proximity task (visibility, obstacle avoidance) acts: a repulsive joint-space
# motion (eq. 6, ``force``), a 1-D equality along the nearest-point direction
# (``distance``), or the velocity damper inequality (``damper``).
PROXIMITY_FORMS = ("force", "distance", "damper")
# The form each method can use, for a scenario's ``form = "auto"``.
FORM_FOR_METHOD = {"paper": "force", "priority": "distance", "hqp": "damper"}
# Profiles of the repulsive gain of the ``force`` form.
FORCE_PROFILES = ("gaussian", "hyperbolic")

# Obstacle shapes (vlink.World). A scenario file can describe every kind but ``mesh``,
# whose vertices come from code.
SHAPE_KINDS = ("sphere", "box", "capsule", "cylinder", "mesh")
SCENARIO_SHAPE_KINDS = tuple(kind for kind in SHAPE_KINDS if kind != "mesh")

# The robot's collision geometry the distance engine uses.
COLLISION_MODES = ("capsules", "convex", "urdf")

# The target's motion in a scenario.
TRAJECTORY_KINDS = ("static", "linear", "circle", "waypoints")

# What closes the loop: vlink's kinematic integrator and geometric camera, or MuJoCo's
# physics and rendered camera.
ENGINES = ("kinematic", "mujoco")
