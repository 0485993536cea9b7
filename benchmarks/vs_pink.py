"""vlink against Pink on the same robot, scene and target: step time and quality.

The scene is samm-visibility: Samm follows a target walking past a pillar, keeping
it at 1.6 m and centred. Both run closed loops in the same process, stepped in turn
(vlink paper, vlink priority, vlink hqp, Pink, then the next step), on the same
machine:

- vlink: the scenario's stack (closure, line of sight + robot avoidance, tracking,
  joint limits, posture); its step is ``Simulation.step``'s (sense + update + solve);
- Pink (``pin-pink``): a ``FrameTask`` on the camera towards the look-at pose (1.6 m
  from the target on the line camera -> target, optical axis on the target), a
  ``PostureTask`` to q0, ``ConfigurationLimit`` and ``VelocityLimit``, and one
  ``SelfCollisionBarrier`` over the pairs (each robot geometry, pillar) of a
  collision model that holds the pillar: Pink's collision barrier. Its step is
  computing the look-at pose, ``Configuration.update`` (kinematics, Jacobians,
  Coal distances of every pair) and ``solve_ik`` with ProxQP. Pink has no
  line-of-sight task: its visibility is whatever the frame task gives.

Quality is measured the same way for both, from each loop's robot configurations:
range error to 1.6 m, bearing (angle between the optical axis and the target), the
target's visibility (in the field of view, not occluded; vlink's camera model),
line-of-sight and robot clearance to the pillar, joint-limit violations.

Usage::

    python benchmarks/vs_pink.py                  # full run (14 s of the scenario)
    python benchmarks/vs_pink.py --short --out /tmp/x
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

import vlink  # noqa: E402
from vlink.scenario.build import build  # noqa: E402
from vlink.scenario import bundled_scenario, target_trajectory  # noqa: E402

HERE = Path(__file__).resolve().parent
SECTION = "## vlink against Pink"
RANGE_GOAL = 1.6  # [m], samm-visibility's
D_MIN = 0.05  # [m], Pink barrier's minimum distance: samm-visibility's robot safety distance


class PinkLoop:
    """Pink's differential IK closed loop on the same robot, target and pillar."""

    def __init__(self, scenario: vlink.Scenario) -> None:
        import coal
        import pink
        from pink.barriers import SelfCollisionBarrier
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self.pink = pink
        robot = vlink.load_robot(scenario.robot.model)
        self.model = robot.model
        self.data = self.model.createData()
        collision = robot.collision_model.copy()
        pillar = scenario.obstacle_data()[0]
        shape = coal.Cylinder(pillar["radius"], pillar["length"])
        placement = pin.SE3(pin.rpy.rpyToMatrix(*pillar.get("rpy", (0.0, 0.0, 0.0))), np.array(pillar["position"]))
        obstacle = collision.addGeometryObject(pin.GeometryObject("pillar", 0, 0, placement, shape))
        robot_geometries = [i for i in range(len(collision.geometryObjects)) if i != obstacle]
        for i in robot_geometries:
            collision.addCollisionPair(pin.CollisionPair(i, obstacle))
        self.collision_model = collision
        self.collision_data = collision.createData()
        self.q = np.asarray(scenario.robot.q0, dtype=float).copy()
        self.configuration = pink.Configuration(self.model, self.data, self.q, collision_model=collision,
                                                collision_data=self.collision_data)
        self.frame_task = FrameTask(scenario.robot.camera, position_cost=1.0, orientation_cost=0.5)
        self.posture_task = PostureTask(cost=1e-3)
        self.posture_task.set_target(self.q)
        self.barrier = SelfCollisionBarrier(n_collision_pairs=len(robot_geometries), gain=1.0, d_min=D_MIN)
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.trajectory = target_trajectory(scenario.target)
        self.dt = scenario.dt
        self.camera_frame = self.model.getFrameId(scenario.robot.camera)

    def look_at(self, target: np.ndarray) -> pin.SE3:
        """Camera pose 1.6 m from ``target`` on the line camera -> target, optical axis
        (z) on it, x horizontal."""
        camera = self.configuration.data.oMf[self.camera_frame].translation
        z = target - camera
        z = z / max(np.linalg.norm(z), 1e-9)
        x = np.cross(np.array([0.0, 0.0, 1.0]), z)
        x = -x / max(np.linalg.norm(x), 1e-9)  # image x to the right: x = z cross up... keep y down
        y = np.cross(z, x)
        return pin.SE3(np.column_stack([x, y, z]), target - RANGE_GOAL * z)

    def step(self, k: int) -> float:
        """One step; returns its time [s] (sense, update, solve; not the integration)."""
        start = time.perf_counter()
        target = np.asarray(self.trajectory.position(k * self.dt), dtype=float)
        self.configuration.update(self.q)
        self.frame_task.set_target(self.look_at(target))
        velocity = self.pink.solve_ik(self.configuration, [self.frame_task, self.posture_task], self.dt,
                                      solver="proxqp", barriers=[self.barrier], limits=self.limits,
                                      safety_break=False)
        elapsed = time.perf_counter() - start
        self.q = pin.integrate(self.model, self.q, velocity * self.dt)
        return elapsed


def quality(chain: vlink.Chain, world: vlink.World, q_robots: np.ndarray, targets: np.ndarray,
            fov: tuple[float, float]) -> dict[str, float]:
    """Quality of a trajectory of robot configurations, the same yardstick for both."""
    query = vlink.DistanceQuery(chain, world)
    lower, upper = chain.robot.model.lowerPositionLimit, chain.robot.model.upperPositionLimit
    half_h, half_v = np.radians(fov[0]) / 2, np.radians(fov[1]) / 2
    ranges, bearings, visible, los, robot, violation = [], [], [], [], [], 0.0
    for q_robot, target in zip(q_robots, targets):
        q = chain.configuration(q_robot, target)
        pan, tilt, r = q[chain.links[0].q_indices]
        camera = chain.camera_pose(q)
        local = camera.actInv(target)
        bearings.append(float(np.arccos(np.clip(local[2] / np.linalg.norm(local), -1.0, 1.0))))
        ranges.append(float(r))
        query.place(q)
        clearance = query.line_of_sight_clearance(0, robot=False)
        in_view = local[2] > 0 and abs(pan) <= half_h and abs(tilt) <= half_v
        visible.append(bool(in_view and not query.is_occluded(0)))
        los.append(clearance)
        robot.append(query.robot_clearance())
        violation = max(violation, float(np.max(lower - q_robot, initial=0.0)), float(np.max(q_robot - upper, initial=0.0)))
    ranges, bearings = np.array(ranges), np.array(bearings)
    return {
        "visible_fraction": float(np.mean(visible)),
        "range_rms_error": float(np.sqrt(np.mean((ranges - RANGE_GOAL) ** 2))),
        "bearing_rms": float(np.sqrt(np.mean(bearings**2))),
        "min_los_clearance": float(np.min(los)),
        "min_robot_clearance": float(np.min(robot)),
        "max_joint_limit_violation": violation,
    }


def run(steps: int | None, warmup: int) -> dict[str, Any]:
    base = bundled_scenario("samm-visibility")
    if steps is not None:
        base = base.with_overrides(duration=base.dt * (steps + warmup + 1))
    builts = {m: build(base, m) for m in common.METHODS}
    pink_loop = PinkLoop(base)
    total = builts["hqp"].simulation.steps
    times: dict[str, list[float]] = {key: [] for key in (*common.METHODS, "pink")}
    q_pink, targets = [], []
    trajectory = target_trajectory(base.target)
    for k in range(total):
        for method, built in builts.items():
            record = built.simulation.step(k)
            if k >= warmup:
                times[method].append(record["step_time"])
        q_pink.append(pink_loop.q.copy())
        targets.append(np.asarray(trajectory.position(k * base.dt), dtype=float))
        elapsed = pink_loop.step(k)
        if k >= warmup:
            times["pink"].append(elapsed)
    chain, world = builts["hqp"].chain, builts["hqp"].world
    fov = base.virtual_link.fov
    result: dict[str, Any] = {"steps": total - warmup, "timing": {}, "quality": {}}
    pink_median = float(np.median(times["pink"]))
    for key, values in times.items():
        median, p95 = common.stats_us(np.array(values))
        result["timing"][key] = {"median_us": median, "p95_us": p95, "ratio_to_pink": 1e-6 * median / pink_median}
    for method, built in builts.items():
        log = built.simulation.arrays()
        result["quality"][method] = quality(chain, world, log["q_robot"], np.array(targets), fov)
    result["quality"]["pink"] = quality(chain, world, np.array(q_pink), np.array(targets), fov)
    return result


def report(result: dict[str, Any], short: bool) -> str:
    import pink

    timing, quality_rows = result["timing"], result["quality"]
    lines = [
        f"`python benchmarks/vs_pink.py{' --short' if short else ''}`: samm-visibility (Samm, one pillar), "
        f"{result['steps']} steps of each loop, stepped in turn in one process. Pink {pink.__version__}: FrameTask "
        "(camera to the look-at pose) + PostureTask, ConfigurationLimit + VelocityLimit, one SelfCollisionBarrier "
        "over the 11 (robot geometry, pillar) pairs, `solve_ik(..., solver=\"proxqp\")`. vlink: the scenario's "
        "5-level stack.",
        "",
        f"Machine: {common.machine()}.",
        "",
        common.markdown_table(["loop", "median [us]", "p95 [us]", "ratio to Pink (median)"], [
            [("vlink " + key) if key != "pink" else "Pink", row["median_us"], row["p95_us"], row["ratio_to_pink"]]
            for key, row in timing.items()]),
        "",
        f"Target: hqp at most half of Pink's step time; measured {timing['hqp']['ratio_to_pink']:.2f}x Pink's.",
        "",
        "Quality (same yardstick for all: vlink's camera model and distance engine on each loop's configurations; "
        "Pink has no line-of-sight task):",
        "",
        common.markdown_table(["loop", "visible fraction", "range RMS error [m]", "bearing RMS [rad]",
                               "min LOS clearance [m]", "min robot clearance [m]", "max limit violation"], [
            [("vlink " + key) if key != "pink" else "Pink", q["visible_fraction"], q["range_rms_error"],
             q["bearing_rms"], q["min_los_clearance"], q["min_robot_clearance"], q["max_joint_limit_violation"]]
            for key, q in quality_rows.items()]),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few steps (for the tests)")
    parser.add_argument("--out", type=Path, help="folder for vs_pink.md/json (default benchmarks/results)")
    parser.add_argument("--readme", type=Path, help="markdown file whose section to (re)write (default "
                        "benchmarks/README.md, or OUT/README.md with --out)")
    args = parser.parse_args(argv)
    try:
        import pink  # noqa: F401
    except ImportError:
        print('vs_pink.py needs Pink: pip install "vlink[bench]" (or pip install pin-pink)', file=sys.stderr)
        return 2
    out = args.out or HERE / "results"
    out.mkdir(parents=True, exist_ok=True)
    readme = args.readme or (out / "README.md" if args.out else HERE / "README.md")
    result = run(8 if args.short else None, 2 if args.short else 10)
    text = report(result, args.short)
    print(text)
    (out / "vs_pink.md").write_text(f"{SECTION}\n\n{text}")
    (out / "vs_pink.json").write_text(json.dumps(result, indent=1))
    common.write_section(readme, SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
