"""Cost of one distance query step for Samm against 1, 4, 16, 64, 256, 1024 obstacles.

A scene has up to 4 obstacles near the robot and its line of sight (within the
influence distance) and the rest scattered 4-20 m away, as in a large room. Each
step moves the arm a little, runs the kinematics once (as ``vlink.State`` does) and
times ``DistanceQuery.update(q, t, data)`` alone: placement, AABB cull, narrow
phase and Jacobians of the active pairs. For comparison, the same step with the
cull disabled (``influence=inf``: every pair goes to the narrow phase) is timed too.

Usage::

    python benchmarks/distance_scaling.py            # full run, writes benchmarks/README.md
    python benchmarks/distance_scaling.py --short    # a few steps (used by the tests)
    python benchmarks/distance_scaling.py --readme other.md
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import vlink

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

COUNTS = (1, 4, 16, 64, 256, 1024)
INFLUENCE = 0.4  # [m], the scenario files' visibility influence
SECTION = "## Distance queries against the number of obstacles"
Q_LOOK_FORWARD = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]


def make_world(count: int, rng: np.random.Generator) -> vlink.World:
    near = [
        vlink.Cylinder(0.12, 2.0, position=(1.6, 0.3, 1.0)),
        vlink.Sphere(0.1, position=(1.1, -0.35, 1.2)),
        vlink.Box((0.3, 0.3, 0.3), position=(0.9, 0.2, 0.4)),
        vlink.Capsule(0.05, 0.4, position=(1.3, 0.0, 1.55), rpy=(0.0, 1.2, 0.0)),
    ]
    obstacles = near[: min(count, len(near))]
    shapes = (vlink.Sphere, vlink.Box, vlink.Capsule, vlink.Cylinder)
    while len(obstacles) < count:
        angle, distance = rng.uniform(0, 2 * np.pi), rng.uniform(4.0, 20.0)
        position = (distance * np.cos(angle), distance * np.sin(angle), rng.uniform(0.0, 2.0))
        kind = shapes[len(obstacles) % len(shapes)]
        size = rng.uniform(0.05, 0.3)
        if kind is vlink.Sphere:
            obstacles.append(kind(size, position=position))
        elif kind is vlink.Box:
            obstacles.append(kind((size, 2 * size, size), position=position, rpy=rng.uniform(-1, 1, 3)))
        else:
            obstacles.append(kind(size, 4 * size, position=position, rpy=rng.uniform(-1, 1, 3)))
    return vlink.World(obstacles)


def time_steps(chain: vlink.Chain, query: vlink.DistanceQuery, steps: int, rng: np.random.Generator) -> tuple[
        np.ndarray, float]:
    data = chain.model.createData()
    camera = chain.camera_pose(Q_LOOK_FORWARD)
    target = camera.act(np.array([0.0, 0.0, 2.0]))
    times, active = [], []
    for step in range(steps):
        q_robot = Q_LOOK_FORWARD + rng.uniform(-0.05, 0.05, Q_LOOK_FORWARD.shape)
        q = chain.configuration(q_robot, target)
        pin.computeJointJacobians(chain.model, data, q)
        start = time.perf_counter()
        proximities = query.update(q, 0.01 * step, data=data)
        times.append(time.perf_counter() - start)
        active.append(len(proximities))
    return np.array(times), float(np.mean(active))


def run(short: bool) -> list[dict[str, float]]:
    robot = vlink.load_robot("samm")
    chain = vlink.attach_virtual_link(robot, "camera", kind="spatial")
    rng = np.random.default_rng(0)
    steps, steps_all = (5, 2) if short else (200, 20)
    rows = []
    for count in COUNTS:
        world = make_world(count, rng)
        query = vlink.DistanceQuery(chain, world, line_of_sight_radius=0.02, influence=INFLUENCE)
        time_steps(chain, query, 2, rng)  # warm-up
        times, active = time_steps(chain, query, steps, rng)
        everything = vlink.DistanceQuery(chain, world, line_of_sight_radius=0.02, influence=math.inf)
        times_all, pairs = time_steps(chain, everything, steps_all, rng)
        row = {
            "obstacles": count,
            "active": active,
            "median_us": 1e6 * float(np.median(times)),
            "p95_us": 1e6 * float(np.percentile(times, 95)),
            "pairs": pairs,
            "all_median_us": 1e6 * float(np.median(times_all)),
        }
        rows.append(row)
        print(
            f"{count:5d} obstacles: median {row['median_us']:8.0f} us  p95 {row['p95_us']:8.0f} us  "
            f"active pairs {active:5.1f}  | no cull ({pairs:.0f} pairs): median {row['all_median_us']:9.0f} us",
            flush=True,
        )
    return rows


def table(rows: list[dict[str, float]], short: bool) -> str:
    """The body of this script's README section (under :data:`SECTION`)."""
    lines = [
        "`python benchmarks/distance_scaling.py" + (" --short" if short else "") + "`: one "
        "`DistanceQuery.update(q, t, data)` for Samm (11 collision primitives, one line-of-sight "
        f"capsule of radius 0.02 m), influence {INFLUENCE} m; up to 4 obstacles near the robot, the "
        "rest 4-20 m away. The kinematics (`computeJointJacobians`) run outside the timed part, once "
        "per step, as in `vlink.State`. \"No cull\" sends every pair to the narrow phase.",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, "
        f"{'short mode (few steps; noisy)' if short else '200 steps per row (no cull: 20)'}.",
        "",
        "| obstacles | active pairs | median [us] | p95 [us] | no cull: pairs | no cull: median [us] |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row['obstacles']} | {row['active']:.1f} | {row['median_us']:.0f} | {row['p95_us']:.0f} | "
            f"{row['pairs']:.0f} | {row['all_median_us']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few steps per row (for the tests)")
    parser.add_argument("--readme", type=Path, default=Path(__file__).resolve().parent / "README.md",
                        help="file whose section to (re)write (default benchmarks/README.md)")
    arguments = parser.parse_args()
    rows = run(arguments.short)
    common.write_section(arguments.readme, SECTION, table(rows, arguments.short))
    print(f"table written to {arguments.readme}")


if __name__ == "__main__":
    main()
