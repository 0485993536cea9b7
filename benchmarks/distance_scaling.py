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


ENGINES = {"compiled": vlink.GeometryModelQuery, "reference": vlink.DistanceQuery}


def states(chain: vlink.Chain, steps: int, rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """Seeded configurations near the forward look (the arm moves a little, the target is 2 m ahead)."""
    camera = chain.camera_pose(Q_LOOK_FORWARD)
    target = camera.act(np.array([0.0, 0.0, 2.0]))
    return [(chain.configuration(Q_LOOK_FORWARD + rng.uniform(-0.05, 0.05, Q_LOOK_FORWARD.shape), target), 0.01 * step)
            for step in range(steps)]


def time_steps(chain: vlink.Chain, query: vlink.DistanceQuery, inputs: list[tuple[np.ndarray, float]]) -> tuple[
        np.ndarray, float]:
    """Thread CPU time of each ``update(q, t, data)``, the kinematics run outside it."""
    data = chain.model.createData()
    times, active = [], []
    for q, t in inputs:
        pin.computeJointJacobians(chain.model, data, q)
        start = time.thread_time()
        proximities = query.update(q, t, data=data)
        times.append(time.thread_time() - start)
        active.append(len(proximities))
    return np.array(times), float(np.mean(active))


def run(short: bool) -> list[dict[str, float]]:
    robot = vlink.load_robot("samm")
    chain = vlink.attach_virtual_link(robot, "camera", kind="spatial")
    rng = np.random.default_rng(0)
    steps, steps_all, repeats = (5, 2, 1) if short else (100, 5, 5)
    rows = []
    for count in COUNTS:
        world = make_world(count, rng)
        inputs = states(chain, steps, rng)
        row: dict[str, float] = {"obstacles": count}
        medians: dict[str, list[float]] = {name: [] for name in ENGINES}
        queries = {name: engine(chain, world, line_of_sight_radius=0.02, influence=INFLUENCE)
                   for name, engine in ENGINES.items()}
        for query in queries.values():
            time_steps(chain, query, inputs[:2])  # warm-up
        for _ in range(repeats):  # the engines alternate, so a load change hits both
            for name, query in queries.items():
                times, active = time_steps(chain, query, inputs)
                medians[name].append(1e6 * float(np.median(times)))
                row[f"{name}_active"] = active
        for name in ENGINES:
            row[f"{name}_median_us"] = float(np.median(medians[name]))
        row["ratio"] = float(np.median(np.array(medians["reference"]) / np.array(medians["compiled"])))
        everything = vlink.GeometryModelQuery(chain, world, line_of_sight_radius=0.02, influence=math.inf)
        times_all, pairs = time_steps(chain, everything, inputs[:steps_all])
        row["pairs"], row["all_median_us"] = pairs, 1e6 * float(np.median(times_all))
        rows.append(row)
        print(
            f"{count:5d} obstacles: compiled median {row['compiled_median_us']:7.0f} us  reference median "
            f"{row['reference_median_us']:7.0f} us  (x{row['ratio']:.2f})  active pairs {row['compiled_active']:4.1f}"
            f"  | no cull ({pairs:.0f} pairs): median {row['all_median_us']:9.0f} us",
            flush=True,
        )
    base = next(row for row in rows if row["obstacles"] == 16)
    for row in rows:
        row["vs16"] = row["compiled_median_us"] / base["compiled_median_us"]
    return rows


def table(rows: list[dict[str, float]], short: bool) -> str:
    """The body of this script's README section (under :data:`SECTION`)."""
    lines = [
        "`python benchmarks/distance_scaling.py" + (" --short" if short else "") + "`: one "
        "`update(q, t, data)` for Samm (11 collision primitives, one line-of-sight capsule of radius "
        f"0.02 m), influence {INFLUENCE} m; up to 4 obstacles near the robot, the rest 4-20 m away. The "
        "kinematics (`computeJointJacobians`) run outside the timed part, once per step, as in "
        "`vlink.State`. *compiled* is `GeometryModelQuery` (the default engine), *reference* "
        "`DistanceQuery`, timed alternately on the same states (thread CPU time, median of the per-step "
        "medians over the repeats); *x* = reference / compiled; *vs 16* = compiled / compiled at 16 "
        "obstacles. \"No cull\" sends every pair of the compiled engine to the narrow phase.",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, "
        f"{'short mode (few steps; noisy)' if short else '100 steps x 5 repeats per row (no cull: 5 steps)'}.",
        "",
        "| obstacles | active pairs | compiled [us] | reference [us] | x | vs 16 | no cull: pairs | no cull [us] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row['obstacles']} | {row['compiled_active']:.1f} | {row['compiled_median_us']:.0f} | "
            f"{row['reference_median_us']:.0f} | {row['ratio']:.2f} | {row['vs16']:.2f} | {row['pairs']:.0f} | "
            f"{row['all_median_us']:.0f} |"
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
