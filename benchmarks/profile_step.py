"""Median cost of one control step, with a breakdown, for measuring before/after a change.

A step is what ``Simulation.step`` times (``step_time`` of the log): sense (camera,
occlusion test, estimator), ``State.update`` (kinematics, distances), the stack's
assembly and the solve; logging is excluded. Cases: ``planar-visibility`` (planar3,
1 obstacle) and ``samm-visibility`` with its pillar alone and with 4 more obstacles
(5), each under ``paper``, ``priority`` and ``hqp``.

The total comes from a plain run (no timer). The breakdown comes from a second
run of the same scenario whose controller fills a :class:`vlink.timing.PhaseTimer`
(``controller.timer``; nothing of vlink is wrapped or replaced). Its clocks cost a
few microseconds per step, so the parts add up to a little more than the plain total:

- ``sense``: the rest of ``Simulation.step`` around the controller (the camera
  with its occlusion test, the estimator);
- ``kinematics``: ``State.update`` without the distance query (phases ``state``
  minus ``distances``);
- ``distances``: the distance engine's update (phase ``distances``);
- ``assembly``: the solver's levels built from the stack (phase ``assembly``);
- ``solve``: the solver, with ``hqp``'s hard bounds (phases ``solve`` + ``bounds``);
- ``other``: the rest of ``Controller.step`` (target velocities, scaling, the
  command).

Usage::

    python benchmarks/profile_step.py              # every case, full runs
    python benchmarks/profile_step.py --short      # 60 steps per case
    python benchmarks/profile_step.py --steps 400 --case samm-5 --method hqp
    python benchmarks/profile_step.py --cprofile samm-5:hqp   # cProfile of one case
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
from typing import Any

import numpy as np

from vlink.scenario.build import build
from vlink.scenario import bundled_scenario
from vlink.timing import PhaseTimer

METHODS = ("paper", "priority", "hqp")

# Four more obstacles for samm-visibility: two near the line of sight's sweep or the
# arm (they give close pairs), two far away (culled by their AABBs).
EXTRA_OBSTACLES = [
    {"name": "ball", "shape": "sphere", "radius": 0.08, "position": [1.2, -0.45, 1.35]},
    {"name": "crate", "shape": "box", "size": [0.3, 0.3, 0.3], "position": [0.9, 0.6, 0.3]},
    {"name": "pipe", "shape": "capsule", "radius": 0.05, "length": 0.6, "position": [5.0, 3.0, 1.0]},
    {"name": "post", "shape": "cylinder", "radius": 0.1, "length": 2.0, "position": [-4.0, -3.0, 1.0]},
]

CASES = {
    "planar3-1": ("planar-visibility", []),
    "samm-1": ("samm-visibility", []),
    "samm-5": ("samm-visibility", EXTRA_OBSTACLES),
}


def scenario_of(case: str, steps: int | None):
    name, extra = CASES[case]
    scenario = bundled_scenario(name)
    overrides: dict[str, Any] = {}
    if extra:
        overrides["obstacles"] = scenario.obstacle_data() + [dict(o) for o in extra]
    duration = scenario.duration if steps is None else steps * scenario.dt
    return scenario.with_overrides(overrides, duration=duration)


def plain_run(case: str, method: str, steps: int | None) -> np.ndarray:
    built = build(scenario_of(case, steps), method)
    log = built.simulation.run()
    return np.asarray(log["step_time"], dtype=float)


def breakdown_run(case: str, method: str, steps: int | None) -> dict[str, np.ndarray]:
    """Per-step phase times [s] of one run, from the controller's own timer."""
    built = build(scenario_of(case, steps), method)
    simulation, controller = built.simulation, built.controller
    timer = PhaseTimer()
    controller.timer = timer
    rows = []
    for k in range(simulation.steps):
        timer.clear()
        record = simulation.step(k)
        phase = timer.last_wall
        rows.append({
            "total": record["step_time"],
            "sense": record["step_time"] - phase["step"],
            "kinematics": phase["state"] - phase.get("distances", 0.0),
            "distances": phase.get("distances", 0.0),
            "assembly": phase["assembly"],
            "solve": phase["solve"] + phase.get("bounds", 0.0),
            "other": phase["step"] - phase["state"] - phase["assembly"] - phase["solve"] - phase.get("bounds", 0.0),
        })
    return {name: np.array([row[name] for row in rows]) for name in rows[0]}


COLUMNS = ("sense", "kinematics", "distances", "assembly", "solve", "other")


def median_us(values: np.ndarray) -> float:
    return 1e6 * float(np.median(values))


def run(cases: list[str], methods: list[str], steps: int | None, warmup: int = 5) -> list[dict[str, Any]]:
    rows = []
    for case in cases:
        for method in methods:
            plain = plain_run(case, method, steps)[warmup:]
            parts = breakdown_run(case, method, steps)
            row = {"case": case, "method": method, "steps": plain.size, "median": median_us(plain),
                   "p95": 1e6 * float(np.percentile(plain, 95))}
            for column in COLUMNS:
                row[column] = median_us(parts[column][warmup:])
            rows.append(row)
            print(format_row(row), flush=True)
    return rows


HEADER = ("| case | method | steps | median [us] | p95 [us] | " + " | ".join(COLUMNS) + " |\n"
          "|---|---|---:|---:|---:|" + "---:|" * len(COLUMNS))


def format_row(row: dict[str, Any]) -> str:
    cells = [row["case"], row["method"], str(row["steps"]), f"{row['median']:.0f}", f"{row['p95']:.0f}"]
    cells += [f"{row[column]:.0f}" for column in COLUMNS]
    return "| " + " | ".join(cells) + " |"


def profile(spec: str, steps: int | None, sort: str, limit: int) -> None:
    case, method = spec.split(":")
    built = build(scenario_of(case, steps), method)
    simulation = built.simulation
    for k in range(5):
        simulation.step(k)
    profiler = cProfile.Profile()
    profiler.enable()
    for k in range(5, simulation.steps):
        simulation.step(k)
    profiler.disable()
    pstats.Stats(profiler).sort_stats(sort).print_stats(limit)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="60 steps per case")
    parser.add_argument("--steps", type=int, default=None, help="steps per case (default: the whole scenario)")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="case(s) to run (default all)")
    parser.add_argument("--method", action="append", choices=METHODS, help="method(s) to run (default all)")
    parser.add_argument("--cprofile", metavar="CASE:METHOD", help="print a cProfile of one case instead")
    parser.add_argument("--sort", default="tottime", help="cProfile sort key (default tottime)")
    parser.add_argument("--limit", type=int, default=40, help="cProfile rows (default 40)")
    args = parser.parse_args(argv)
    steps = 60 if args.short else args.steps
    if args.cprofile:
        profile(args.cprofile, steps, args.sort, args.limit)
        return
    print(HEADER)
    run(args.case or list(CASES), args.method or list(METHODS), steps)


if __name__ == "__main__":
    main()
