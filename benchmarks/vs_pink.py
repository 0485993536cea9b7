"""vlink against Pink on the same robot, scene and target: step time and quality.

The scene is samm-visibility: Samm follows a target walking past a pillar, keeping
it at 1.6 m and centred. Both run closed loops in the same process, stepped in turn
(vlink paper, vlink priority, vlink hqp, Pink, then the next step), on the same
machine:

- vlink: the scenario's stack (closure, line of sight + robot avoidance, tracking,
  joint limits, posture); what is timed is the controller's step alone (phase
  ``"step"`` of :class:`vlink.timing.PhaseTimer`: target velocities, kinematics and
  distances, assembly, bounds, solve), not the simulated camera around it;
- Pink (``pin-pink``): a ``FrameTask`` on the camera towards the look-at pose (1.6 m
  from the target on the line camera -> target, optical axis on the target), a
  ``PostureTask`` to q0, ``ConfigurationLimit`` and ``VelocityLimit``, and one
  ``SelfCollisionBarrier`` over the pairs (each robot geometry, pillar) of a
  collision model that holds the pillar: Pink's collision barrier. What is timed is
  its controller: ``Configuration.update`` (kinematics, Jacobians, Coal distances of
  every pair), the task targets (the look-at pose) and ``solve_ik`` with ProxQP; not
  the target's motion (its "camera") nor the integration. Pink has no line-of-sight
  task: its visibility is whatever the frame task gives.

The comparison is made fair in three ways. Like with like: controller against
controller, on the same clocks (``time.thread_time`` for CPU, ``time.perf_counter``
for wall), read around the same work. The same gains: a Pink task gain is a
fraction of the error removed per step (its rate is gain / dt), vlink's gains are
rates in 1/s, so Pink's frame task gets vlink's tracking gain times dt and its
posture task vlink's posture gain times dt (Pink's barrier gain is a rate in 1/s
already, ``dh/dt >= -gain h``: it gets vlink's obstacle-avoidance gain as it is).
Repeats: the whole run three times (fresh loops each time), each loop's median and
p95 per repeat, its ratio to Pink's median in the same repeat (the machine's drift
falls on both alike); the table gives the median over the repeats and the ratios'
range.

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
from vlink.timing import PhaseTimer  # noqa: E402

SECTION = "## vlink against Pink"
RANGE_GOAL = 1.6  # [m], samm-visibility's
D_MIN = 0.05  # [m], Pink barrier's minimum distance: samm-visibility's robot safety distance
REPEATS = 3


class PinkLoop:
    """Pink's differential IK closed loop on the same robot, target and pillar."""

    def __init__(self, scenario: vlink.Scenario, gains: dict[str, float], robot: vlink.Robot | None = None,
                 range_goal: float = RANGE_GOAL) -> None:
        import pink
        from pink.barriers import SelfCollisionBarrier
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self.pink = pink
        # ``robot``: the scenario's own (mobile base, locked joints), e.g. ``build(...).robot``;
        # by default the bare model, which is samm-visibility's robot.
        robot = robot or vlink.load_robot(scenario.robot.model)
        self.range_goal = float(range_goal)
        self.model = robot.model
        self.data = self.model.createData()
        collision = robot.collision_model.copy()
        # Some robots come with self-collision pairs (a UR5's): the barrier is robot vs
        # obstacles only, as vlink's obstacle avoidance.
        collision.removeAllCollisionPairs()
        robot_geometries = list(range(len(collision.geometryObjects)))
        # One barrier over the pairs (each robot geometry, each obstacle) of the scene.
        for index, entry in enumerate(vlink.World.from_data(scenario.obstacle_data())):
            name = entry.name or f"obstacle_{index}"
            obstacle = collision.addGeometryObject(pin.GeometryObject(name, 0, 0, entry.pose_at(0.0), entry.make_shape()))
            for i in robot_geometries:
                collision.addCollisionPair(pin.CollisionPair(i, obstacle))
        self.pairs = len(collision.collisionPairs)
        self.collision_model = collision
        self.collision_data = collision.createData()
        self.q = np.asarray(scenario.robot.q0, dtype=float).copy()
        self.configuration = pink.Configuration(self.model, self.data, self.q, collision_model=collision,
                                                collision_data=self.collision_data)
        # Pink's task gain is the fraction of the error removed per step (a rate of
        # gain / dt); vlink's are rates [1/s]: the same rate is vlink's gain * dt.
        dt = scenario.dt
        self.frame_task = FrameTask(scenario.robot.camera, position_cost=1.0, orientation_cost=0.5,
                                    gain=gains["tracking"] * dt)
        self.posture_task = PostureTask(cost=1e-3, gain=gains["posture"] * dt)
        self.posture_task.set_target(self.q)
        # The barrier's gain is a rate already (dh/dt >= -gain h).
        self.barrier = SelfCollisionBarrier(n_collision_pairs=self.pairs, gain=gains["avoidance"],
                                            d_min=D_MIN)
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.trajectory = target_trajectory(scenario.target)
        self.dt = scenario.dt
        self.camera_frame = self.model.getFrameId(scenario.robot.camera)

    def look_at(self, target: np.ndarray) -> pin.SE3:
        """Camera pose ``range_goal`` from ``target`` on the line camera -> target, optical axis
        (z) on it, x horizontal."""
        camera = self.configuration.data.oMf[self.camera_frame].translation
        z = target - camera
        z = z / max(np.linalg.norm(z), 1e-9)
        x = np.cross(np.array([0.0, 0.0, 1.0]), z)
        x = -x / max(np.linalg.norm(x), 1e-9)  # image x to the right: x = z cross up... keep y down
        y = np.cross(z, x)
        return pin.SE3(np.column_stack([x, y, z]), target - self.range_goal * z)

    def step(self, k: int) -> tuple[float, float]:
        """One step; returns the controller's thread CPU and wall time [s]: the
        kinematics and distances, the task targets and the solve (not the target's
        motion, not the integration)."""
        target = np.asarray(self.trajectory.position(k * self.dt), dtype=float)
        wall, cpu = time.perf_counter(), time.thread_time()
        self.configuration.update(self.q)
        self.frame_task.set_target(self.look_at(target))
        velocity = self.pink.solve_ik(self.configuration, [self.frame_task, self.posture_task], self.dt,
                                      solver="proxqp", barriers=[self.barrier], limits=self.limits,
                                      safety_break=False)
        wall, cpu = time.perf_counter() - wall, time.thread_time() - cpu
        self.q = pin.integrate(self.model, self.q, velocity * self.dt)
        return cpu, wall


def quality(chain: vlink.Chain, world: vlink.World, q_robots: np.ndarray, targets: np.ndarray,
            fov: tuple[float, float], range_goal: float = RANGE_GOAL) -> dict[str, float]:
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
        "range_rms_error": float(np.sqrt(np.mean((ranges - range_goal) ** 2))),
        "bearing_rms": float(np.sqrt(np.mean(bearings**2))),
        "min_los_clearance": float(np.min(los)),
        "min_robot_clearance": float(np.min(robot)),
        "max_joint_limit_violation": violation,
    }


def vlink_gains(built: Any) -> dict[str, float]:
    """vlink's gains [1/s] of the tasks Pink has a counterpart of."""
    gains = {type(task).__name__: float(task.gain) for task in built.stack.tasks}
    return {"tracking": gains["Tracking"], "posture": gains["Posture"], "avoidance": gains["ObstacleAvoidance"]}


CLOCKS = ("cpu", "wall")


def run_once(base: vlink.Scenario, warmup: int) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, Any]]:
    """One repeat: fresh loops stepped in turn; per loop and clock, the step times [s]."""
    builts = {m: build(base, m) for m in common.METHODS}
    timers = {}
    for method, built in builts.items():
        # Only the whole step is read: the phases nested in it are not timed.
        timers[method] = built.controller.timer = PhaseTimer(phases=("step",))
    gains = vlink_gains(builts["hqp"])
    pink_loop = PinkLoop(base, gains)
    total = builts["hqp"].simulation.steps
    times: dict[str, dict[str, list[float]]] = {key: {"cpu": [], "wall": []} for key in (*common.METHODS, "pink")}
    q_pink, targets = [], []
    trajectory = target_trajectory(base.target)
    for k in range(total):
        for method, built in builts.items():
            built.simulation.step(k)
            if k >= warmup:
                times[method]["cpu"].append(timers[method].last_cpu["step"])
                times[method]["wall"].append(timers[method].last_wall["step"])
        q_pink.append(pink_loop.q.copy())
        targets.append(np.asarray(trajectory.position(k * base.dt), dtype=float))
        cpu, wall = pink_loop.step(k)
        if k >= warmup:
            times["pink"]["cpu"].append(cpu)
            times["pink"]["wall"].append(wall)
    loops = {"builts": builts, "q_pink": np.array(q_pink), "targets": np.array(targets), "gains": gains,
             "steps": total - warmup}
    return {key: {c: np.array(v) for c, v in value.items()} for key, value in times.items()}, loops


def run(steps: int | None, warmup: int, repeats: int = REPEATS) -> dict[str, Any]:
    base = bundled_scenario("samm-visibility")
    if steps is not None:
        base = base.with_overrides(duration=base.dt * (steps + warmup + 1))
    result: dict[str, Any] = {"repeats": [], "timing": {}, "quality": {}}
    loops: dict[str, Any] = {}
    for repeat in range(repeats):
        times, loops_r = run_once(base, warmup)
        if repeat == 0:
            loops = loops_r  # the runs are deterministic: quality from the first
        row: dict[str, Any] = {}
        for key, clocks in times.items():
            row[key] = {}
            for clock in CLOCKS:
                median, p95 = common.stats_us(clocks[clock])
                pink_median = float(np.median(times["pink"][clock]))
                row[key][clock] = {"median_us": median, "p95_us": p95, "ratio_to_pink": 1e-6 * median / pink_median}
        result["repeats"].append(row)
    result["steps"], result["gains"] = loops["steps"], loops["gains"]
    for key in result["repeats"][0]:
        result["timing"][key] = {}
        for clock in CLOCKS:
            values = {stat: [r[key][clock][stat] for r in result["repeats"]] for stat in
                      ("median_us", "p95_us", "ratio_to_pink")}
            result["timing"][key][clock] = {
                "median_us": float(np.median(values["median_us"])),
                "p95_us": float(np.median(values["p95_us"])),
                "ratio_to_pink": float(np.median(values["ratio_to_pink"])),
                "ratio_min": float(np.min(values["ratio_to_pink"])),
                "ratio_max": float(np.max(values["ratio_to_pink"])),
            }
    builts = loops["builts"]
    chain, world = builts["hqp"].chain, builts["hqp"].world
    fov = base.virtual_link.fov
    for method, built in builts.items():
        log = built.simulation.arrays()
        result["quality"][method] = quality(chain, world, log["q_robot"], loops["targets"], fov)
    result["quality"]["pink"] = quality(chain, world, loops["q_pink"], loops["targets"], fov)
    return result


def _ratio(row: dict[str, float]) -> str:
    return f"{row['ratio_to_pink']:.2f} [{row['ratio_min']:.2f}, {row['ratio_max']:.2f}]"


def report(result: dict[str, Any], short: bool) -> str:
    import pink

    timing, quality_rows, gains = result["timing"], result["quality"], result["gains"]
    dt = bundled_scenario("samm-visibility").dt
    name = lambda key: ("vlink " + key) if key != "pink" else "Pink"  # noqa: E731
    lines = [
        f"`python benchmarks/vs_pink.py{' --short' if short else ''}`: samm-visibility (Samm, one pillar), "
        f"{len(result['repeats'])} repeats of {result['steps']} steps of each loop, stepped in turn in one process. "
        f"Pink {pink.__version__}: FrameTask (camera to the look-at pose) + PostureTask, ConfigurationLimit + "
        "VelocityLimit, one SelfCollisionBarrier over the 11 (robot geometry, pillar) pairs, "
        "`solve_ik(..., solver=\"proxqp\")`. vlink: the scenario's 5-level stack.",
        "",
        f"Machine: {common.machine()}.",
        "",
        "How the comparison is made fair:",
        "",
        "- controller against controller: vlink's `Controller.step` (its `\"step\"` phase of `vlink.timing.PhaseTimer`, "
        "the only phase timed: kinematics, distances, assembly, bounds, solve), not the simulated camera; Pink's "
        "`Configuration.update` (kinematics, Coal distances), the frame task's look-at target and `solve_ik`, not the "
        "target's motion nor the integration;",
        f"- the same gains: a Pink task gain is the fraction of the error removed per step (a rate of gain / dt), vlink's "
        f"are rates in 1/s, so Pink's frame task runs at vlink's tracking gain x dt = {gains['tracking']:g} x {dt:g} = "
        f"{gains['tracking'] * dt:g} and its posture at {gains['posture']:g} x {dt:g} = {gains['posture'] * dt:g} "
        f"(before: 1, a rate of 1/dt = {1 / dt:g}/s); its barrier's gain is a rate already (dh/dt >= -gain h) and is "
        f"vlink's obstacle-avoidance gain, {gains['avoidance']:g}/s;",
        "- the same clocks, read around that work: thread CPU time (`time.thread_time`) and wall time "
        "(`time.perf_counter`); each repeat builds fresh loops; per repeat a loop's median and p95 and its ratio to "
        "Pink's median in the same repeat. The table: the median over the repeats, and the ratio's range [min, max].",
        "",
        common.markdown_table(
            ["loop", "CPU median [us]", "CPU p95 [us]", "CPU ratio to Pink (median)", "wall median [us]",
             "wall p95 [us]", "wall ratio to Pink (median)"],
            [[name(key), row["cpu"]["median_us"], row["cpu"]["p95_us"], _ratio(row["cpu"]), row["wall"]["median_us"],
              row["wall"]["p95_us"], _ratio(row["wall"])] for key, row in timing.items()]),
        "",
        f"Target (issue 15): hqp step / Pink step <= 0.25; measured {timing['hqp']['cpu']['ratio_to_pink']:.2f} (CPU), "
        f"{timing['hqp']['wall']['ratio_to_pink']:.2f} (wall). priority <= 0.5: {timing['priority']['cpu']['ratio_to_pink']:.2f}"
        f" (CPU); paper <= 0.3: {timing['paper']['cpu']['ratio_to_pink']:.2f} (CPU).",
        "",
        "Quality (same yardstick for all: vlink's camera model and distance engine on each loop's configurations; "
        "Pink has no line-of-sight task):",
        "",
        common.markdown_table(["loop", "visible fraction", "range RMS error [m]", "bearing RMS [rad]",
                               "min LOS clearance [m]", "min robot clearance [m]", "max limit violation"], [
            [name(key), q["visible_fraction"], q["range_rms_error"],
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
    out, readme = common.output_paths(args.out, args.readme)
    result = run(8 if args.short else None, 2 if args.short else 10)
    text = report(result, args.short)
    print(text)
    common.publish(out, readme, "vs_pink", SECTION, text, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
