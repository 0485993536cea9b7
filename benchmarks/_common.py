"""Shared pieces of the benchmark scripts: scenes, instrumented steps, the cost floor, tables.

Not part of the package: the scripts in this folder import it (``python
benchmarks/step_cost.py`` puts this folder first on ``sys.path``).

Scenes are bundled scenarios changed through :meth:`vlink.Scenario.with_overrides`,
so every benchmark runs what ``vlink run`` would run: samm-visibility (closure,
line of sight + robot avoidance, tracking, joint limits, posture: 5 levels) with
obstacles placed around the camera's line of sight, and the same stack on a large
model (TIAGo, 15 DOF with an omnidirectional base).
"""

from __future__ import annotations

import json
import os
import platform
import re
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

import vlink
from vlink.scenario.build import Built, build
from vlink.scenario import Scenario, bundled_scenario
from vlink.tasks import ProximityTask
from vlink.timing import PhaseTimer

METHODS = ("paper", "priority", "hqp")
RANGE_GOAL = 1.6  # [m], samm-visibility's tracking goal
LARGE_MODEL = dict(model="tiago_no_hand", mobile_base="omni", camera="xtion_rgb_optical_frame")


# -- machine and markdown ------------------------------------------------------------------
def machine() -> str:
    """One line naming the machine, Python and the compiled libraries' versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import proxsuite

    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}, Python {platform.python_version()}, "
        f"pin {pin.__version__}, coal {coal.__version__}, proxsuite {proxsuite.__version__}, numpy {np.__version__}"
    )


def write_section(path: Path, title: str, body: str) -> None:
    """Replace the section ``title`` (a ``## `` heading) of ``path``, or append it.

    The other sections (e.g. distance_scaling.py's) are left as they are.
    """
    path = Path(path)
    section = f"{title}\n\n{body.strip()}\n"
    text = path.read_text() if path.exists() else "# Benchmarks\n\nResults of the scripts in this folder.\n"
    pattern = re.compile(rf"^{re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def output_paths(out: Path | None, readme: Path | None) -> tuple[Path, Path]:
    """A script's ``--out`` and ``--readme``: the folder for its tables and data (made if missing;
    default benchmarks/results) and the markdown file whose section it rewrites (default
    benchmarks/README.md, or OUT/README.md with ``--out``)."""
    here = Path(__file__).resolve().parent
    folder = out or here / "results"
    folder.mkdir(parents=True, exist_ok=True)
    return folder, readme or (folder / "README.md" if out else here / "README.md")


def publish(out: Path, readme: Path, stem: str, title: str, text: str, data: Any, **json_options: Any) -> None:
    """A script's results: ``stem.md`` (the section ``title``) and ``stem.json`` (``data``) in ``out``,
    and the section in ``readme`` (:func:`write_section`)."""
    (out / f"{stem}.md").write_text(f"{title}\n\n{text}")
    (out / f"{stem}.json").write_text(json.dumps(data, indent=1, **json_options))
    write_section(readme, title, text)


def relative_path(path: Path, base: Path) -> str:
    """``path`` relative to ``base`` (for links in a README), else absolute."""
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path.resolve())


def markdown_table(headers: list[str], rows: Iterable[Iterable[Any]], align: str | None = None) -> str:
    """A markdown table; numbers right-aligned unless ``align`` says otherwise."""
    rows = [list(row) for row in rows]
    align = align or "l" + "r" * (len(headers) - 1)
    marks = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(marks[a] for a in align) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(fmt(value) for value in row) + " |")
    return "\n".join(lines)


def fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if not np.isfinite(value):
            return "-"
        if value == 0.0:
            return "0"
        if abs(value) >= 100:
            return f"{value:.0f}"
        if abs(value) >= 1:
            return f"{value:.1f}"
        return f"{value:.3g}"
    return str(value)


# -- scenes ---------------------------------------------------------------------------------
def obstacles_around(camera: pin.SE3, count: int, rng: np.random.Generator, near: int = 4) -> list[dict[str, Any]]:
    """``count`` obstacles: up to ``near`` within the influence distance of the camera's
    line of sight (optical axis z, target at ``RANGE_GOAL``), the rest 4-20 m away."""
    def at(local: tuple[float, float, float]) -> list[float]:
        return [float(c) for c in camera.act(np.array(local))]

    close = [
        # A pillar beside the line of sight: 0.3 m off the axis, radius 0.12 m.
        dict(shape="cylinder", radius=0.12, length=2.0, position=at((0.3, 0.0, 1.1))[:2] + [1.0]),
        dict(shape="sphere", radius=0.1, position=at((-0.35, -0.2, 0.8))),
        dict(shape="capsule", radius=0.05, length=0.4, position=at((0.0, -0.45, 1.3)), rpy=[0.0, 1.2, 0.0]),
        dict(shape="box", size=[0.3, 0.3, 0.3], position=at((0.5, 0.7, 0.5))),
    ]
    obstacles = close[: min(near, count)]
    shapes = ("sphere", "box", "capsule", "cylinder")
    while len(obstacles) < count:
        angle, distance = rng.uniform(0, 2 * np.pi), rng.uniform(4.0, 20.0)
        position = [float(distance * np.cos(angle)), float(distance * np.sin(angle)), float(rng.uniform(0.0, 2.0))]
        shape, size = shapes[len(obstacles) % 4], float(rng.uniform(0.05, 0.3))
        entry: dict[str, Any] = dict(shape=shape, position=position)
        if shape == "sphere":
            entry.update(radius=size)
        elif shape == "box":
            entry.update(size=[size, 2 * size, size], rpy=[float(a) for a in rng.uniform(-1, 1, 3)])
        else:
            entry.update(radius=size, length=4 * size, rpy=[float(a) for a in rng.uniform(-1, 1, 3)])
        obstacles.append(entry)
    for index, entry in enumerate(obstacles):
        entry["name"] = f"obstacle_{index}"
    return obstacles


# samm-visibility's stack cut to 2..5 levels (closure always first, tracking always in).
_LEVEL_TASKS = {
    2: ("closure", "tracking"),
    3: ("closure", "visibility", "obstacle_avoidance", "tracking"),
    4: ("closure", "visibility", "obstacle_avoidance", "tracking", "joint_limits"),
    5: ("closure", "visibility", "obstacle_avoidance", "tracking", "joint_limits", "posture"),
}


def spatial_scene(
    robot: str = "samm",
    obstacles: int = 5,
    levels: int = 5,
    method: str = "hqp",
    duration: float = 2.0,
    seed: int = 0,
    near: int = 4,
) -> Scenario:
    """samm-visibility on ``robot`` (``"samm"`` or ``"large"``) with ``obstacles`` obstacles."""
    base = bundled_scenario("samm-visibility")
    overrides: dict[str, Any] = {}
    q0 = np.asarray(base.robot.q0, dtype=float)
    model_name, mobile_base, camera_frame = base.robot.model, base.robot.mobile_base, base.robot.camera
    if robot == "large":
        model_name, mobile_base, camera_frame = LARGE_MODEL["model"], LARGE_MODEL["mobile_base"], LARGE_MODEL["camera"]
        q0 = pin.neutral(vlink.load_robot(model_name, mobile_base=mobile_base).model)
        overrides.update({f"robot.{key}": value for key, value in LARGE_MODEL.items()})
        overrides["robot.q0"] = [float(v) for v in q0]
    elif robot != "samm":
        raise ValueError(f"robot {robot!r}: 'samm' or 'large'")
    chain = vlink.attach_virtual_link(vlink.load_robot(model_name, mobile_base=mobile_base), camera_frame)
    camera = chain.camera_pose(np.concatenate([q0, np.zeros(chain.model.nq - chain.robot_nq)]))
    target = camera.act(np.array([0.0, 0.0, RANGE_GOAL]))
    # The target walks sideways (camera x, kept horizontal) at 0.15 m/s, as in samm-visibility.
    velocity = 0.15 * camera.rotation[:, 0]
    velocity[2] = 0.0
    tasks = []
    for task in base.to_dict()["tasks"]:
        if task["type"] in _LEVEL_TASKS[levels]:
            task = dict(task)
            task.pop("q_ref", None)  # the posture's reference defaults to q0 (of whichever robot)
            tasks.append(task)
    overrides.update({
        "target.start": [float(c) for c in target],
        "target.velocity": [float(c) for c in velocity],
        "obstacles": obstacles_around(camera, obstacles, np.random.default_rng(seed), near=near),
        "tasks": tasks,
    })
    return base.with_overrides(overrides, method=method, duration=duration, seed=seed)


def planar_scene(method: str, duration: float = 2.0) -> Scenario:
    """The bundled planar-visibility scenario (planar3, one obstacle)."""
    return bundled_scenario("planar-visibility").with_overrides(method=method, duration=duration)


def build_links(scenario: Scenario, links: int, method: str) -> Built:
    """``scenario`` (samm) with ``links`` virtual links (camera, camera_left,
    camera_right, flange) to the one target; closure of every link first, a tracking
    task per link at the tracking level."""
    from vlink.scenario.build import influence_of
    from vlink.scenario import target_trajectory

    cameras = ("camera", "camera_left", "camera_right", "flange")[:links]
    built = build(scenario, method)
    if links == 1:
        return built
    vl = scenario.virtual_link
    chain = built.chain
    for camera in cameras[1:]:
        chain = vlink.attach_virtual_link(chain, camera, kind="spatial", fov=vl.fov, depth_range=vl.depth_range)
    old = built.stack
    levels = []
    for group in old.levels:
        tasks = []
        for task in group:
            kind = type(task)
            if kind is vlink.TargetClosure:
                tasks += [vlink.TargetClosure(chain, link=i, gain=task.gain, name=f"closure[{i}]") for i in range(links)]
            elif kind is vlink.Tracking:
                tasks += [vlink.Tracking(chain, range_goal=RANGE_GOAL, gain=task.gain, link=i, name=f"tracking[{i}]")
                          for i in range(links)]
            elif isinstance(task, ProximityTask):
                tasks.append(kind(chain, name=task.name, influence=task.influence, safety=task.safety, gain=task.gain,
                                  form=task.form, profile=task.profile, f_max=task.f_max, sigma=task.sigma, G=task.G))
            elif kind is vlink.JointLimits:
                tasks.append(vlink.JointLimits(chain, gain=task.gain, margin=task.margin, name=task.name))
            elif kind is vlink.Posture:
                tasks.append(vlink.Posture(chain, q_ref=np.asarray(scenario.robot.q0), gain=task.gain, name=task.name))
            else:
                raise TypeError(f"task {task.name!r} of type {kind.__name__}: not handled by build_links")
        levels.append(tasks)
    stack = vlink.TaskStack(levels)
    radius = vl.line_of_sight_radius
    distances = vlink.DistanceQuery(chain, built.world, line_of_sight_radius=radius, influence=influence_of(stack))
    controller = vlink.Controller(chain, stack, method=method, dt=scenario.dt, distances=distances,
                                  damping=scenario.solver.damping if method != "hqp" else 0.0)
    simulation = vlink.Simulation(
        chain, controller, target_trajectory(scenario.target), q0=scenario.robot.q0, dt=scenario.dt,
        duration=scenario.duration, world=built.world if len(built.world) else None, line_of_sight_radius=radius,
        noise=[scenario.sensor.noise] * links, occlusion=scenario.sensor.occlusion,
        velocity_known=scenario.target.velocity_known, seed=scenario.seed,
    )
    return Built(scenario, built.robot, chain, built.world, stack, controller, simulation)


# -- timing -----------------------------------------------------------------------------------
def run_alternating(builts: dict[str, Built], steps: int, warmup: int = 3) -> dict[str, np.ndarray]:
    """Step every simulation in turn (one step of each, then the next), so that the
    machine's drift (clock, other load) falls on all of them alike; returns the step
    times [s] (``Simulation.step``'s own: sense + update + solve, no logging)."""
    times: dict[str, list[float]] = {key: [] for key in builts}
    total = min(warmup + steps, min(b.simulation.steps for b in builts.values()))
    for k in range(total):
        for key, built in builts.items():
            record = built.simulation.step(k)
            if k >= warmup:
                times[key].append(record["step_time"])
    return {key: np.array(value) for key, value in times.items()}


def stats_us(times: np.ndarray) -> tuple[float, float]:
    """Median and 95th percentile in [us]."""
    if len(times) == 0:
        return float("nan"), float("nan")
    return 1e6 * float(np.median(times)), 1e6 * float(np.percentile(times, 95))


@dataclass
class StepProbe:
    """What one instrumented step did: phase times [s] and the compiled calls to replay."""

    phases: dict[str, float] = field(default_factory=dict)
    coal_pairs: list[tuple[Any, Any, Any, Any]] = field(default_factory=list)
    proxsuite_us: float = 0.0
    qp_calls: int = 0
    levels: tuple[Any, ...] = ()
    active_pairs: int = 0


class Instrument:
    """Times the phases of a built scenario's step (a breakdown) and records its
    compiled calls (the floor), through vlink's public hooks only:

    - the controller's :class:`vlink.timing.PhaseTimer` (``controller.timer``) for
      the phases;
    - ``DistanceQuery.record_pairs`` for every narrow-phase pair the step evaluated
      (the controller's query, and the simulation's true-world query when it is
      another one);
    - ``hqp``: ProxSuite's own timers (``backend_options={"compute_timings": True}``
      of :class:`vlink.HierarchicalQP`, read as ``Solution.backend_time``).

    Used on a separate copy of the scene: the timers and records cost a few
    microseconds each, so the headline medians come from an untouched run.
    """

    def __init__(self, built: Built) -> None:
        self.built = built
        self.probe = StepProbe()
        self.timer = PhaseTimer()
        controller = built.controller
        controller.timer = self.timer
        queries = [controller.state.distances, built.simulation.truth]
        self.queries = [query for n, query in enumerate(queries)
                        if isinstance(query, vlink.DistanceQuery) and all(query is not q for q in queries[:n])]
        for query in self.queries:
            query.record_pairs = True
        solver = controller.solver
        if isinstance(solver, vlink.HierarchicalQP) and solver.backend == "proxsuite":
            solver.backend_options = {**(solver.backend_options or {}), "compute_timings": True}

    def step(self, k: int) -> StepProbe:
        self.probe = probe = StepProbe()
        self.timer.clear()
        for query in self.queries:
            query.recorded_pairs.clear()
        record = self.built.simulation.step(k)
        phases = probe.phases
        phases.update({PHASE_NAMES.get(name, name): value for name, value in self.timer.last_wall.items()})
        phases["total"] = record["step_time"]
        for query in self.queries:
            probe.coal_pairs += [(p.geometry_a, p.pose_a, p.geometry_b, p.pose_b) for p in query.recorded_pairs]
        controller = self.built.controller
        command = controller.last_command
        if command is not None:
            solution = command.solution
            probe.qp_calls = solution.qp_solves
            probe.proxsuite_us = 1e6 * (solution.backend_time or 0.0)  # setup + solve [us]
            probe.levels = command.levels
        probe.active_pairs = len(controller.state.proximities)
        return probe


# The controller's phase names (vlink.timing.PHASES) as the breakdown calls them.
PHASE_NAMES = {"step": "controller", "solve": "solve"}


def breakdown_us(probe: StepProbe, method: str) -> dict[str, float]:
    """Phase times [us] of one step: sense, kinematics, distances, assembly, solve, other."""
    p = {key: 1e6 * value for key, value in probe.phases.items()}
    distances = p.get("distances", 0.0)
    kinematics = p.get("state", 0.0) - distances
    # The controller's phases (vlink.timing): "assembly" builds the levels (for paper,
    # the closure rows and the joint-space motions), "solve" runs the solver ("bounds",
    # hqp's hard bounds, counts with it).
    assembly, solve = p.get("assembly", 0.0), p.get("solve", 0.0) + p.get("bounds", 0.0)
    controller = p.get("controller", 0.0)
    return {
        "sense": p["total"] - controller,
        "kinematics": kinematics,
        "distances": distances,
        "assembly": assembly,
        "solve": solve,
        "other": controller - p.get("state", 0.0) - assembly - solve,
    }


_REQUEST = coal.DistanceRequest()
_REQUEST.enable_signed_distance = True


def floor_us(built: Built, probe: StepProbe, method: str, repeat: int = 3) -> dict[str, float]:
    """The step's irreducible cost [us]: its compiled calls, replayed and timed alone.

    - kinematics: ``computeJointJacobians`` + ``updateFramePlacements`` (what
      ``vlink.State`` runs), one ``getFrameJacobian`` per virtual link and one
      ``getJointJacobian`` per active pair (the pairs' point Jacobians);
    - distances: one ``coal.distance`` per narrow-phase pair the step evaluated
      (sensing's occlusion test and the controller's query alike);
    - solve: ``paper``/``priority``: per level, the projected matrix and one
      ``np.linalg.solve`` of its Gram matrix (what a Cholesky-based pseudo-inverse
      costs); ``hqp``: ProxSuite's own ``results.info.run_time`` (setup + solve),
      summed over the step's QPs.

    Each part is the minimum over ``repeat`` replays (the floor: no cache misses
    added by the timing loop itself).
    """
    chain = built.chain
    model, data = chain.model, chain.model.createData()
    q = np.array(built.controller.state.q)
    frames = [link.target_frame_id for link in chain.links]
    joints = [int(model.frames[frame].parentJoint) for frame in frames]
    pairs = probe.active_pairs
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def kinematics() -> None:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for frame in frames:
            pin.getFrameJacobian(model, data, frame, lwa)
        for index in range(pairs):
            pin.getJointJacobian(model, data, joints[index % len(joints)], lwa)

    def distances() -> None:
        for g1, t1, g2, t2 in probe.coal_pairs:
            coal.distance(g1, t1, g2, t2, _REQUEST, coal.DistanceResult())

    n = int(model.nv)
    grams = []
    if method != "hqp":
        equalities = [level.A for level in probe.levels if getattr(level, "A", None) is not None and level.A.size]
        if method == "paper":
            equalities = equalities[:1]  # J_t only: eq. (12)'s xi is a plain sum
        for A in equalities:
            grams.append((A, np.eye(n), np.ones(A.shape[0])))

    def solve() -> None:
        for A, N, b in grams:
            P = A @ N
            np.linalg.solve(P @ P.T + 1e-12 * np.eye(P.shape[0]), b)

    def best(function: Callable[[], None]) -> float:
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
        return 1e6 * min(times)

    parts = {"kinematics": best(kinematics), "distances": best(distances)}
    if method == "hqp" and probe.qp_calls == 0:
        # hqp solved every level in closed form (no inequality active): its floor is
        # the closed-form one.
        grams.extend((A, np.eye(n), np.ones(A.shape[0])) for A in
                     (level.A for level in probe.levels if getattr(level, "A", None) is not None and level.A.size))
    parts["solve"] = probe.proxsuite_us + (best(solve) if grams else 0.0)
    parts["total"] = sum(parts.values())
    return parts


def instrumented(built: Built, steps: int, warmup: int = 3) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """Median breakdown [us], median floor [us] and mean counts over ``steps`` steps."""
    instrument = Instrument(built)
    method = built.controller.method
    rows, floors, counts = [], [], []
    total = min(warmup + steps, built.simulation.steps)
    for k in range(total):
        probe = instrument.step(k)
        if k < warmup:
            continue
        rows.append(breakdown_us(probe, method))
        floors.append(floor_us(built, probe, method))
        counts.append({"coal_pairs": len(probe.coal_pairs), "active_pairs": probe.active_pairs,
                       "qp_calls": probe.qp_calls})
    median = lambda dicts: {key: float(np.median([d[key] for d in dicts])) for key in dicts[0]}  # noqa: E731
    mean = lambda dicts: {key: float(np.mean([d[key] for d in dicts])) for key in dicts[0]}  # noqa: E731
    return median(rows), median(floors), mean(counts)


__all__ = [
    "METHODS", "RANGE_GOAL", "Instrument", "breakdown_us", "build_links", "floor_us", "fmt", "instrumented", "machine",
    "markdown_table", "obstacles_around", "output_paths", "publish", "planar_scene", "run_alternating", "spatial_scene", "stats_us",
    "write_section",
]
