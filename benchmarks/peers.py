"""vlink against its peers, Pink and mink: the same scenes stepped in turn, controller time and quality.

Issue 15, item 6. One process, three parts:

1. **samm-visibility** (Samm, one pillar, the target walking past it): six closed
   loops stepped in turn (step k of every loop, then step k + 1): vlink ``paper``,
   ``priority``, ``hqp`` (the ProxSuite cascade, scenario override ``solver.backend``), ``hqp daqp``
   (the same law on backend ``"daqp"``, the default since the run below showed it the faster),
   Pink and mink;
2. **other robots**: a UR5 and a Panda (fingers locked) on the omni base, the poses
   and the target/ball layout of ``tests/test_any_robot.py`` with samm-visibility's
   5-level stack (range goal 1.5 m), vlink's three laws, Pink and mink;
3. **obstacles**: samm-visibility with 16 and with 1024 obstacles (4 near the line of
   sight, the rest 4-20 m away: ``_common.obstacles_around``), vlink's three laws,
   the 16 and 1024 loops of a law stepped in turn; the ratio 1024 / 16 per law.

And ``import vlink`` in a fresh interpreter.

The peers' loops (``vs_pink.PinkLoop`` and :class:`MinkLoop` here):

- Pink: ``FrameTask`` on the camera toward the look-at pose (the range goal from the
  target on the line camera -> target, optical axis on it), ``PostureTask`` to q0,
  ``ConfigurationLimit`` + ``VelocityLimit``, one ``SelfCollisionBarrier`` over the
  pairs (each robot geometry, each obstacle), ``solve_ik(..., solver="proxqp")``;
- mink: the same tasks and limits on a MuJoCo model of the same robot and obstacles
  (``vlink.mujoco.build_mujoco_model``): ``FrameTask`` (the camera's body),
  ``PostureTask``, ``ConfigurationLimit``, ``VelocityLimit`` (the URDF's velocity
  limits), ``CollisionAvoidanceLimit`` (robot geoms vs the obstacles),
  ``solve_ik(..., solver="daqp")``.

How the comparison is made fair:

- controller against controller: vlink's ``Controller.step`` (phase ``"step"`` of
  :class:`vlink.timing.PhaseTimer`: kinematics, distances, assembly, bounds, solve),
  not the simulated camera around it; Pink's and mink's ``Configuration.update``
  (kinematics, distances), the look-at target and ``solve_ik``; neither the target's
  motion nor the integration (done outside the timed part for every loop);
- the same gains: Pink's and mink's task gains are the fraction of the error removed
  per step (a rate of gain / dt), vlink's are rates [1/s]: the frame task gets vlink's
  tracking gain x dt, the posture task vlink's posture gain x dt. Pink's barrier gain
  is a rate (dh/dt >= -gain h): vlink's obstacle-avoidance gain; mink's collision
  limit is a fraction per step (d' >= -gain (d - d_min) / dt): that gain x dt. mink's
  collision detection distance is vlink's obstacle-avoidance influence, its minimum
  distance (and Pink's d_min) vlink's robot safety distance; both peers'
  configuration limits at Pink's default gain (0.5);
- the same clocks, read around that work: thread CPU (``time.thread_time``) and wall
  (``time.perf_counter``); three repeats, each with fresh loops; per repeat a loop's
  median and p95 and its ratio to Pink's (and mink's) median in the same repeat, so
  the machine's drift falls on both sides alike. Tables: the median over the repeats
  and the ratio's range [min, max].

Quality is measured the same way for every loop, from its robot configurations
(``vs_pink.quality``: vlink's camera model and distance engine): visible fraction (in
the field of view, not occluded), range and bearing errors, line-of-sight and robot
clearance, joint-limit violation.

Usage::

    python benchmarks/peers.py                  # full run (several minutes)
    python benchmarks/peers.py --short --out /tmp/x
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
import vlink.mujoco  # noqa: E402, F401, I001 - first: it sets MUJOCO_GL before mujoco's first import
import _common as common  # noqa: E402
import vs_pink  # noqa: E402

import vlink  # noqa: E402
from vlink.scenario import bundled_scenario, target_trajectory  # noqa: E402
from vlink.scenario.build import Built, build  # noqa: E402
from vlink.scenario.load import loads_scenario  # noqa: E402
from vlink.timing import PhaseTimer  # noqa: E402

SECTION = "## vlink against its peers: Pink and mink"
CLOCKS = ("cpu", "wall")
REPEATS = 3
# vlink's loops: (name, method, scenario overrides).
VLINK_LOOPS = (("paper", "paper", {}), ("priority", "priority", {}), ("hqp", "hqp", {"backend": "proxsuite"}),
               ("hqp daqp", "hqp", {"backend": "daqp"}))
NAMES = {"paper": "vlink paper", "priority": "vlink priority", "hqp": "vlink hqp (proxsuite)", "hqp daqp": "vlink hqp (daqp)",
         "pink": "Pink", "mink": "mink"}
ROBOT_RANGE_GOAL = 1.5  # [m], the range goal of tests/test_any_robot.py's scenes


def look_at(camera: np.ndarray, target: np.ndarray, range_goal: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and position of the camera ``range_goal`` from ``target`` on the line
    camera -> target, optical axis (z) on it, x horizontal (as ``vs_pink.PinkLoop``)."""
    z = target - camera
    z = z / max(np.linalg.norm(z), 1e-9)
    x = -np.cross(np.array([0.0, 0.0, 1.0]), z)
    x = x / max(np.linalg.norm(x), 1e-9)
    return np.column_stack([x, np.cross(z, x), z]), target - range_goal * z


class MinkLoop:
    """mink's differential IK closed loop on a MuJoCo model of the same robot and obstacles."""

    def __init__(self, scenario: vlink.Scenario, built: Built, gains: dict[str, float], range_goal: float,
                 influence: float, safety: float) -> None:
        import mink
        import mujoco

        from vlink.mujoco import JointMap, build_mujoco_model

        self.mink, self.mujoco = mink, mujoco
        robot = built.robot
        model = build_mujoco_model(robot, built.world)
        self.model, self.range_goal, self.dt = model, float(range_goal), scenario.dt
        self.joint_map = JointMap(robot.model, model)
        self.qpos = self.joint_map.full_qpos(np.asarray(scenario.robot.q0, dtype=float))
        self.configuration = mink.Configuration(model, self.qpos.copy())
        dt = scenario.dt
        # mink's task gains are fractions of the error per step, like Pink's: vlink's rate x dt.
        self.frame = mink.FrameTask(scenario.robot.camera, "body", position_cost=1.0, orientation_cost=0.5,
                                    gain=gains["tracking"] * dt)
        posture = mink.PostureTask(model, cost=1e-3, gain=gains["posture"] * dt)
        posture.set_target(self.qpos)
        self.tasks = [self.frame, posture]
        pinocchio_model = robot.model
        velocities = {name: float(pinocchio_model.velocityLimit[pinocchio_model.joints[pinocchio_model.getJointId(name)].idx_v])
                      for name in self.joint_map.names}
        robot_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] != 0]
        obstacles = [f"obstacle:{entry.name or f'obstacle_{i}'}" for i, entry in enumerate(built.world)]
        self.limits = [
            mink.ConfigurationLimit(model, gain=0.5),  # Pink's default configuration-limit gain
            mink.VelocityLimit(model, velocities),
            # A fraction per step of (d - d_min) / dt: vlink's avoidance rate x dt.
            mink.CollisionAvoidanceLimit(model, [(robot_geoms, obstacles)], gain=gains["avoidance"] * dt,
                                         minimum_distance_from_collisions=safety,
                                         collision_detection_distance=influence),
        ]
        self.camera = model.body(scenario.robot.camera).id
        self.trajectory = target_trajectory(scenario.target)

    @property
    def q(self) -> np.ndarray:
        """The robot's configuration in vlink's (Pinocchio's) joint order."""
        return np.asarray(self.joint_map.q_of(self.qpos), dtype=float)

    def step(self, k: int) -> tuple[float, float]:
        """One step; returns the controller's thread CPU and wall time [s] (kinematics,
        distances, the look-at target, the solve; not the target's motion nor the integration)."""
        mink = self.mink
        target = np.asarray(self.trajectory.position(k * self.dt), dtype=float)
        wall, cpu = time.perf_counter(), time.thread_time()
        self.configuration.update(self.qpos)
        rotation, position = look_at(self.configuration.data.xpos[self.camera], target, self.range_goal)
        self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position))
        velocity = mink.solve_ik(self.configuration, self.tasks, self.dt, solver="daqp", limits=self.limits)
        wall, cpu = time.perf_counter() - wall, time.thread_time() - cpu
        self.mujoco.mj_integratePos(self.model, self.qpos, velocity, self.dt)
        return cpu, wall


# -- scenes ---------------------------------------------------------------------------------
def robot_scenario(robot: str) -> vlink.Scenario:
    """The UR5 or Panda scene of tests/test_any_robot.py (its pose, target and ball) with
    samm-visibility's stack: closure, line of sight + robot avoidance, tracking (1.5 m),
    joint limits, posture (to q0); no search, as samm-visibility."""
    from test_any_robot import PANDA, UR5

    scenario = loads_scenario({"ur5": UR5, "panda": PANDA}[robot])
    tasks = []
    for task in bundled_scenario("samm-visibility").to_dict()["tasks"]:
        task = dict(task)
        task.pop("q_ref", None)  # the posture's reference defaults to q0, this robot's
        if task["type"] == "tracking":
            task["range_goal"] = ROBOT_RANGE_GOAL
        tasks.append(task)
    return scenario.with_overrides({"tasks": tasks, "target.estimator.search": False})


def _task(scenario: vlink.Scenario, kind: str) -> dict[str, Any]:
    return next(task for task in scenario.to_dict()["tasks"] if task["type"] == kind)


def range_goal_of(scenario: vlink.Scenario) -> float:
    return float(_task(scenario, "tracking").get("range_goal", common.RANGE_GOAL))


def timed_build(scenario: vlink.Scenario, method: str, overrides: dict[str, Any] | None = None) -> Built:
    built = build(scenario.with_overrides(**(overrides or {})) if overrides else scenario, method)
    # Only the whole step is read: the phases nested in it are not timed.
    built.controller.timer = PhaseTimer(phases=("step",))
    return built


# -- one scene, every loop in turn ----------------------------------------------------------
def run_scene(scenario: vlink.Scenario, warmup: int, repeats: int, mink: bool) -> dict[str, Any]:
    """Every loop on ``scenario``, stepped in turn, ``repeats`` times with fresh loops."""
    range_goal = range_goal_of(scenario)
    avoidance = _task(scenario, "obstacle_avoidance")
    rows, first = [], None
    for repeat in range(repeats):
        builts = {name: timed_build(scenario, method, overrides) for name, method, overrides in VLINK_LOOPS}
        gains = vs_pink.vlink_gains(builts["hqp"])
        peers: dict[str, Any] = {"pink": vs_pink.PinkLoop(scenario, gains, robot=builts["hqp"].robot,
                                                          range_goal=range_goal)}
        if mink:
            peers["mink"] = MinkLoop(scenario, builts["hqp"], gains, range_goal, float(avoidance["influence"]),
                                     float(avoidance["safety"]))
        times = {key: {c: [] for c in CLOCKS} for key in (*builts, *peers)}
        q_peers: dict[str, list[np.ndarray]] = {key: [] for key in peers}
        targets = []
        trajectory = target_trajectory(scenario.target)
        total = builts["hqp"].simulation.steps
        for k in range(total):
            for name, built in builts.items():
                built.simulation.step(k)
                if k >= warmup:
                    timer = built.controller.timer
                    times[name]["cpu"].append(timer.last_cpu["step"])
                    times[name]["wall"].append(timer.last_wall["step"])
            targets.append(np.asarray(trajectory.position(k * scenario.dt), dtype=float))
            for name, loop in peers.items():
                q_peers[name].append(loop.q.copy())
                cpu, wall = loop.step(k)
                if k >= warmup:
                    times[name]["cpu"].append(cpu)
                    times[name]["wall"].append(wall)
        rows.append(_repeat_row(times))
        if repeat == 0:  # the loops are deterministic: quality from the first repeat
            first = (builts, q_peers, np.array(targets), gains, total - warmup)
    builts, q_peers, targets, gains, steps = first
    chain, world = builts["hqp"].chain, builts["hqp"].world
    fov = scenario.virtual_link.fov
    quality = {name: vs_pink.quality(chain, world, built.simulation.arrays()["q_robot"], targets, fov, range_goal)
               for name, built in builts.items()}
    quality.update({name: vs_pink.quality(chain, world, np.array(q), targets, fov, range_goal)
                    for name, q in q_peers.items()})
    return {"repeats": rows, "timing": _summary(rows), "quality": quality, "gains": gains, "steps": steps,
            "dt": scenario.dt}


def _repeat_row(times: dict[str, dict[str, list[float]]]) -> dict[str, Any]:
    """Per loop and clock: median, p95 [us] and the ratios to Pink's and mink's medians
    of the same repeat."""
    medians = {key: {c: float(np.median(v[c])) for c in CLOCKS} for key, v in times.items()}
    row: dict[str, Any] = {}
    for key, clocks in times.items():
        row[key] = {}
        for clock in CLOCKS:
            median, p95 = common.stats_us(np.array(clocks[clock]))
            entry = {"median_us": median, "p95_us": p95}
            for peer in ("pink", "mink"):
                if peer in medians:
                    entry[f"ratio_to_{peer}"] = 1e-6 * median / medians[peer][clock]
            row[key][clock] = entry
    return row


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The median over the repeats of every number, and each ratio's range."""
    summary: dict[str, Any] = {}
    for key in rows[0]:
        summary[key] = {}
        for clock in CLOCKS:
            entry: dict[str, float] = {}
            for stat in rows[0][key][clock]:
                values = [r[key][clock][stat] for r in rows]
                entry[stat] = float(np.median(values))
                if stat.startswith("ratio"):
                    entry[stat + "_min"], entry[stat + "_max"] = float(np.min(values)), float(np.max(values))
            entry["p95_over_median"] = entry["p95_us"] / entry["median_us"]
            summary[key][clock] = entry
    return summary


# -- obstacles -----------------------------------------------------------------------------
def run_obstacles(duration: float, warmup: int, repeats: int, counts: tuple[int, int] = (16, 1024)) -> dict[str, Any]:
    """vlink's laws on samm-visibility with ``counts`` obstacles (4 near), stepped in turn."""
    rows, quality = [], {}
    for repeat in range(repeats):
        builts = {(method, n): timed_build(common.spatial_scene("samm", obstacles=n, method=method, duration=duration),
                                           method) for method in common.METHODS for n in counts}
        times = {key: [] for key in builts}
        total = min(b.simulation.steps for b in builts.values())
        for k in range(total):
            for key, built in builts.items():
                built.simulation.step(k)
                if k >= warmup:
                    times[key].append(built.controller.timer.last_cpu["step"])
        row = {}
        for method in common.METHODS:
            few, many = (float(np.median(times[(method, n)])) for n in counts)
            row[method] = {"few_us": 1e6 * few, "many_us": 1e6 * many, "ratio": many / few,
                           "few_p95_us": common.stats_us(np.array(times[(method, counts[0])]))[1],
                           "many_p95_us": common.stats_us(np.array(times[(method, counts[1])]))[1]}
        rows.append(row)
        if repeat == 0:
            for (method, n), built in builts.items():
                log = built.simulation.arrays()
                trajectory = target_trajectory(built.scenario.target)
                targets = np.array([trajectory.position(k * built.scenario.dt) for k in range(len(log["q_robot"]))])
                quality[f"{method} {n}"] = vs_pink.quality(built.chain, built.world, log["q_robot"], targets,
                                                           built.scenario.virtual_link.fov)
    summary = {}
    for method in common.METHODS:
        values = {stat: [r[method][stat] for r in rows] for stat in rows[0][method]}
        summary[method] = {stat: float(np.median(v)) for stat, v in values.items()}
        summary[method]["ratio_min"], summary[method]["ratio_max"] = min(values["ratio"]), max(values["ratio"])
    return {"counts": list(counts), "repeats": rows, "summary": summary, "quality": quality, "steps": total - warmup}


def import_time(repeats: int) -> dict[str, list[float]]:
    """``import vlink`` in a fresh interpreter [s], ``repeats`` times: bare (vlink's
    top-level names load lazily, so this is the package's own start-up) and with what a
    control loop uses resolved (``vlink.build``, ``vlink.Controller``: the kinematics,
    distance engine, laws and ProxSuite)."""
    codes = {"bare": "import vlink",
             "loop": "import vlink; vlink.build; vlink.Controller; vlink.GeometryModelQuery; vlink.HierarchicalQP"}
    times: dict[str, list[float]] = {}
    for name, code in codes.items():
        probe = f"import time; t = time.perf_counter(); {code}; print(time.perf_counter() - t)"
        times[name] = [float(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
                             .stdout.strip()) for _ in range(repeats)]
    return times


def run(short: bool) -> dict[str, Any]:
    repeats = 1 if short else REPEATS
    warmup = 2 if short else 10
    samm = bundled_scenario("samm-visibility")
    if short:
        samm = samm.with_overrides(duration=samm.dt * (8 + warmup + 1))
    result: dict[str, Any] = {"short": short, "samm": run_scene(samm, warmup, repeats, mink=True), "robots": {}}
    for robot in ("ur5", "panda"):
        scenario = robot_scenario(robot)
        if short:
            scenario = scenario.with_overrides(duration=scenario.dt * (6 + warmup + 1))
        result["robots"][robot] = run_scene(scenario, warmup, repeats, mink=True)
    result["obstacles"] = run_obstacles(0.1 if short else 3.0, warmup, repeats)
    result["import_s"] = import_time(1 if short else 5)
    return result


# -- report --------------------------------------------------------------------------------
def _range(entry: dict[str, float], stat: str) -> str:
    if stat not in entry:
        return "-"
    return f"{entry[stat]:.2f} [{entry[stat + '_min']:.2f}, {entry[stat + '_max']:.2f}]"


def _timing_table(timing: dict[str, Any]) -> str:
    return common.markdown_table(
        ["loop", "CPU median [us]", "CPU p95 [us]", "p95 / median", "CPU / Pink", "CPU / mink", "wall median [us]",
         "wall / Pink"],
        [[NAMES[key], row["cpu"]["median_us"], row["cpu"]["p95_us"], f"{row['cpu']['p95_over_median']:.2f}",
          _range(row["cpu"], "ratio_to_pink"), _range(row["cpu"], "ratio_to_mink"), row["wall"]["median_us"],
          _range(row["wall"], "ratio_to_pink")] for key, row in timing.items()])


def _quality_table(quality: dict[str, Any]) -> str:
    return common.markdown_table(
        ["loop", "visible fraction", "range RMS error [m]", "bearing RMS [rad]", "min LOS clearance [m]",
         "min robot clearance [m]", "max limit violation"],
        [[NAMES[key], q["visible_fraction"], q["range_rms_error"], q["bearing_rms"], q["min_los_clearance"],
          q["min_robot_clearance"], q["max_joint_limit_violation"]] for key, q in quality.items()])


def verdict(measured: float, bound: float) -> str:
    """``yes`` / ``no`` and by how much (measured / bound)."""
    factor = measured / bound
    return f"yes ({factor:.2f}x the bound)" if measured <= bound else f"no, {factor:.1f}x over"


def targets(result: dict[str, Any]) -> list[list[str]]:
    """The README's Performance rows: target, measured, met?"""
    timing = result["samm"]["timing"]
    cpu = lambda key, stat: timing[key]["cpu"][stat]  # noqa: E731
    rows = []
    # hqp's number is its default backend's (daqp); the ProxSuite cascade's beside it.
    default, cascade = "hqp daqp", "hqp"
    for peer, bound in (("pink", 0.25), ("mink", 1.0)):
        ratio = f"ratio_to_{peer}"
        rows.append([f"`hqp` step / {'Pink' if peer == 'pink' else 'mink'} step <= {bound}",
                     f"{cpu(default, ratio):.2f} [{cpu(default, ratio + '_min'):.2f}, "
                     f"{cpu(default, ratio + '_max'):.2f}] ({cpu(default, 'median_us'):.0f} us against "
                     f"{cpu(peer, 'median_us'):.0f} us; backend daqp, the default); the ProxSuite cascade "
                     f"{cpu(cascade, ratio):.2f}",
                     verdict(cpu(default, ratio), bound)])
    for key, bound in (("priority", 0.5), ("paper", 0.3)):
        rows.append([f"`{key}` step / Pink step <= {bound}",
                     f"{cpu(key, 'ratio_to_pink'):.2f} [{cpu(key, 'ratio_to_pink_min'):.2f}, "
                     f"{cpu(key, 'ratio_to_pink_max'):.2f}] ({cpu(key, 'median_us'):.0f} us)",
                     verdict(cpu(key, "ratio_to_pink"), bound)])
    spreads = {key: cpu(key, "p95_over_median") for key in ("paper", "priority", "hqp", "hqp daqp")}
    rows.append(["p95 / median <= 3, every method",
                 ", ".join(f"{v:.2f} ({k})" for k, v in spreads.items()) +
                 f"; Pink {cpu('pink', 'p95_over_median'):.2f}, mink {cpu('mink', 'p95_over_median'):.2f}",
                 verdict(max(spreads.values()), 3.0)])
    obstacles = result["obstacles"]["summary"]
    worst = max(row["ratio"] for row in obstacles.values())
    rows.append(["1024 far obstacles / 16 <= 2",
                 ", ".join(f"{row['ratio']:.2f} ({m})" for m, row in obstacles.items()), verdict(worst, 2.0)])
    bare, loop = (float(np.median(result["import_s"][key])) for key in ("bare", "loop"))
    rows.append(["`import vlink` <= 1 s", f"{loop:.2f} s with a control loop's modules resolved (`vlink.build`, "
                 f"`vlink.Controller`, ...), {bare:.3f} s bare (lazy top-level names); median of "
                 f"{len(result['import_s']['loop'])} fresh interpreters", verdict(loop, 1.0)])
    return rows


def report(result: dict[str, Any], load: str) -> str:
    from importlib.metadata import version

    short = result["short"]
    samm, gains = result["samm"], result["samm"]["gains"]
    dt = samm["dt"]
    lines = [
        f"`python benchmarks/peers.py{' --short' if short else ''}`: {len(samm['repeats'])} repeat(s), each with fresh "
        f"loops stepped in turn in one process. Pink {version('pin-pink')} (`solve_ik(..., solver=\"proxqp\")`), "
        f"mink {version('mink')} (`solver=\"daqp\"`), mujoco {version('mujoco')}, daqp {version('daqp')}.",
        "",
        f"Machine: {common.machine()}. Load: {load}.",
        "",
        "Fair how (details in the script's docstring): controller against controller (vlink's `Controller.step`, "
        "read from its `vlink.timing.PhaseTimer` phase `\"step\"`; Pink's and mink's `Configuration.update`, look-at "
        "target and `solve_ik`; no simulated camera, no integration, no target motion), the same gains (a peer's "
        f"task gain = vlink's rate x dt: frame {gains['tracking']:g} x {dt:g}, posture {gains['posture']:g} x {dt:g}; "
        f"Pink's barrier gain is a rate, {gains['avoidance']:g}/s; mink's collision limit a fraction per step, "
        f"{gains['avoidance']:g} x {dt:g}), the same clocks (thread CPU, wall), the ratios taken within each repeat. "
        "Tables: median over the repeats; ratios as median [min, max] over the repeats.",
        "",
        f"### samm-visibility (Samm, one pillar; {samm['steps']} steps per repeat)",
        "",
        _timing_table(samm["timing"]),
        "",
        "Quality of the same loops (vlink's yardstick on each loop's configurations; Pink and mink have no "
        "line-of-sight task):",
        "",
        _quality_table(samm["quality"]),
        "",
    ]
    for robot, scene in result["robots"].items():
        note = "" if "mink" in scene["timing"] else (" mink not run: `build_mujoco_model` keeps the locked finger "
                                                      "joints, which `JointMap` will not match with the Pinocchio model.")
        lines += [f"### {robot} on the omni base ({scene['steps']} steps per repeat, dt {scene['dt']:g} s)", "",
                  "Pose, target and ball of `tests/test_any_robot.py`, samm-visibility's 5-level stack (range goal "
                  f"{ROBOT_RANGE_GOAL} m).{note}", "",
                  _timing_table(scene["timing"]), "", _quality_table(scene["quality"]), ""]
    obstacles = result["obstacles"]
    few, many = obstacles["counts"]
    lines += [
        f"### samm-visibility with {few} and {many} obstacles ({obstacles['steps']} steps per repeat)",
        "",
        f"4 obstacles near the line of sight, the rest 4-20 m away (`_common.obstacles_around`); per law, its {few} "
        f"and {many} loops stepped in turn; thread CPU of `Controller.step`; quality on the same yardstick as above.",
        "",
        common.markdown_table(
            ["law", f"{few}: median [us]", f"{few}: p95", f"{many}: median [us]", f"{many}: p95", f"{many} / {few}",
             f"visible fraction ({few} / {many})", f"min LOS clearance [m] ({few} / {many})"],
            [[m, row["few_us"], row["few_p95_us"], row["many_us"], row["many_p95_us"],
              f"{row['ratio']:.2f} [{row['ratio_min']:.2f}, {row['ratio_max']:.2f}]",
              f"{common.fmt(obstacles['quality'][f'{m} {few}']['visible_fraction'])} / "
              f"{common.fmt(obstacles['quality'][f'{m} {many}']['visible_fraction'])}",
              f"{common.fmt(obstacles['quality'][f'{m} {few}']['min_los_clearance'])} / "
              f"{common.fmt(obstacles['quality'][f'{m} {many}']['min_los_clearance'])}"]
             for m, row in obstacles["summary"].items()]),
        "",
        "### Targets (issue 15)",
        "",
        common.markdown_table(["target, samm-visibility, same run", "measured (CPU)", "met?"], targets(result), "lll"),
        "",
    ]
    return "\n".join(lines)


def machine_load() -> str:
    try:
        return "load average " + ", ".join(Path("/proc/loadavg").read_text().split()[:3]) + " (1, 5, 15 min)"
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few steps, one repeat (for the tests)")
    parser.add_argument("--out", type=Path, help="folder for peers.md/json (default benchmarks/results)")
    parser.add_argument("--readme", type=Path, help="markdown file whose section to (re)write (default "
                        "benchmarks/README.md, or OUT/README.md with --out)")
    args = parser.parse_args(argv)
    try:
        import mink  # noqa: F401
        import pink  # noqa: F401
    except ImportError:
        print('peers.py needs Pink and mink: pip install "vlink[bench,interop]"', file=sys.stderr)
        return 2
    out, readme = common.output_paths(args.out, args.readme)
    before = machine_load()
    result = run(args.short)
    load = f"{before} at the start, {machine_load()} at the end"
    result["load"] = load
    text = report(result, load)
    print(text)
    common.publish(out, readme, "peers", SECTION, text, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
