"""Pink and mink, alone and with vlink's barriers (vlink.interop), beside vlink's own laws.

Six closed loops on the samm-visibility scene (Samm, the pillar, the target walking
past it), stepped in turn in one process (step k of every loop, then step k + 1):

- ``Pink``: FrameTask (camera to the look-at pose 1.6 m from the target) + PostureTask,
  ConfigurationLimit + VelocityLimit, one SelfCollisionBarrier (robot geometries vs
  the pillar), ``solve_ik(..., solver="daqp")``;
- ``Pink + vlink``: the same plus ``vlink.interop.pink.LineOfSightBarrier`` and
  ``FieldOfViewBarrier`` (the two lines);
- ``mink``: the same tasks on a MuJoCo model of Samm
  (``vlink.mujoco.build_mujoco_model``), ConfigurationLimit,
  VelocityLimit, CollisionAvoidanceLimit (robot geoms vs the pillar), daqp;
- ``mink + vlink``: plus ``vlink.interop.mink.LineOfSightBarrier`` and ``FieldOfViewBarrier``;
- ``vlink priority``, ``vlink hqp``: the scenario's own stack (``vlink.build``).

The Pink and mink loops are the tests' (``tests/interop/interop_loops.py``), so what is
timed is what the tests check. Quality is measured the same way for all from each
loop's robot configurations: visible fraction (in the field of view and depth range,
not occluded; vlink's camera model) and the line of sight's least clearance to the
pillar. Time per step is the controller's alone (Pink/mink: look-at pose, target
updates, ``Configuration.update`` and ``solve_ik``; vlink: ``Controller.step``), as
thread CPU time (``time.thread_time``) and wall time (``time.perf_counter``), medians.

Usage::

    python benchmarks/interop.py            # the bundled scenario, 14 s
    python benchmarks/interop.py --short    # the tests' scene: target from (2.6, -0.5, 1.0), 7 s
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "interop"))
import interop_loops as loops  # noqa: E402

import vlink  # noqa: E402
from vlink.timing import PhaseTimer  # noqa: E402


class VlinkLoop:
    """vlink's own controller on the same scene, its Controller.step timed."""

    def __init__(self, scene: loops.Scene, method: str) -> None:
        self.built = vlink.build(scene.scenario, method)
        # The controller's own clock of its whole step (the public hook; nothing is wrapped).
        self.timer = self.built.controller.timer = PhaseTimer(phases=("step",))
        self.cpu: list[float] = []
        self.wall: list[float] = []

    def step(self, k: int) -> None:
        self.timer.clear()
        self.built.simulation.step(k)
        if "step" in self.timer.last_cpu:  # a step the simulation held still has no controller step
            self.cpu.append(self.timer.last_cpu["step"])
            self.wall.append(self.timer.last_wall["step"])

    def q_robot(self) -> np.ndarray:
        return np.array(self.built.simulation.q_robot, dtype=float)


def run(short: bool, warmup: int = 10) -> list[dict]:
    scene = loops.samm_scene(duration=7.0) if short else _bundled_scene()
    steps = scene.scenario.steps
    peers = {
        "Pink": loops.PinkLoop(scene, with_vlink=False),
        "Pink + vlink": loops.PinkLoop(scene, with_vlink=True),
        "mink": loops.MinkLoop(scene, with_vlink=False),
        "mink + vlink": loops.MinkLoop(scene, with_vlink=True),
    }
    own = {"vlink priority": VlinkLoop(scene, "priority"), "vlink hqp": VlinkLoop(scene, "hqp")}
    judge = loops.Judge(scene)
    records = {name: loops.Record() for name in (*peers, *own)}
    cpu = {name: [] for name in peers}
    wall = {name: [] for name in peers}
    failures: dict[str, str] = {}
    for k in range(steps):
        target = scene.trajectory.position(k * scene.dt)
        for name, loop in peers.items():
            if name in failures:
                continue
            judge(loop.q_robot(), target, records[name])
            start_wall, start_cpu = time.perf_counter(), time.thread_time()
            try:
                loop.step(k)
            except Exception as error:  # a QP that fails ends that loop, reported
                failures[name] = f"step {k}: {type(error).__name__}"
                continue
            cpu[name].append(time.thread_time() - start_cpu)
            wall[name].append(time.perf_counter() - start_wall)
        for name, loop in own.items():
            judge(loop.q_robot(), target, records[name])
            loop.step(k)
    rows = []
    for name in (*peers, *own):
        record = records[name]
        c = own[name].cpu if name in own else cpu[name]
        w = own[name].wall if name in own else wall[name]
        rows.append({
            "loop": name,
            "steps": len(record.visible),
            "visible_fraction": float(np.mean(record.visible)),
            "min_los_clearance": float(np.min(record.clearance)),
            "cpu_us": 1e6 * float(np.median(c[warmup:])),
            "wall_us": 1e6 * float(np.median(w[warmup:])),
            "failure": failures.get(name, ""),
        })
    return rows


def _bundled_scene() -> loops.Scene:
    scenario = vlink.load_scenario(vlink.bundled_scenarios()["samm-visibility"])
    built = vlink.build(scenario)
    return loops.Scene(scenario, built.chain, built.world, vlink.target_trajectory(scenario.target), scenario.dt,
                       tuple(scenario.virtual_link.fov), tuple(scenario.virtual_link.depth_range))


def report(rows: list[dict], short: bool) -> str:
    from importlib.metadata import version

    scene = ("the tests' scene (target from (2.6, -0.5, 1.0) at 0.15 m/s, 7 s)" if short
             else "the bundled samm-visibility (14 s)")
    lines = [f"`python benchmarks/interop.py{' --short' if short else ''}`: {scene}, six loops stepped in turn; "
             f"Pink {version('pin-pink')}, mink {version('mink')}, safety distance {loops.SAFETY} m.",
             "",
             "| loop | visible fraction | min LOS clearance [m] | CPU [us/step] | wall [us/step] | note |",
             "|:---|---:|---:|---:|---:|:---|"]
    for row in rows:
        lines.append(f"| {row['loop']} | {row['visible_fraction']:.3f} | {row['min_los_clearance']:.3f} | "
                     f"{row['cpu_us']:.0f} | {row['wall_us']:.0f} | {row['failure']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="the tests' 7 s scene instead of the 14 s scenario")
    args = parser.parse_args(argv)
    try:
        import mink  # noqa: F401
        import pink  # noqa: F401
    except ImportError:
        print('interop.py needs Pink and mink: pip install "vlink[interop]"', file=sys.stderr)
        return 2
    print(report(run(args.short), args.short))
    return 0


if __name__ == "__main__":
    sys.exit(main())
