"""Median cost of one control step, with a breakdown, for measuring before/after a change.

A step is what ``Simulation.step`` times (``step_time`` of the log): sense (camera,
occlusion test, estimator), ``State.update`` (kinematics, distances), the stack's
assembly and the solve; logging is excluded. Cases: ``planar-visibility`` (planar3,
1 obstacle) and ``samm-visibility`` with its pillar alone and with 4 more obstacles
(5), each under ``paper``, ``priority`` and ``hqp``.

The total comes from a plain run (nothing wrapped). The breakdown comes from a second
run of the same scenario in which a few methods are wrapped with timers (a wrapper
costs ~0.3 us, so the parts add up to a little more than the plain total):

- ``sense``: ``SimulatedCamera.measure`` (incl. the occlusion test);
- ``kinematics``: ``State.update`` without the distance query;
- ``distances``: ``DistanceQuery.update`` of the controller's state;
- ``assembly``: ``TaskStack.build`` (paper: the tasks' rows inside its step);
- ``solve``: the solver (``PrioritySolver.solve``, ``HierarchicalQP.solve``,
  ``paper_law_unchecked``, the law the controller calls);
- ``other``: the rest of the step (estimator, controller's scaling, ...).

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
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

import vlink.control.controller as controller_module
from vlink.scenario.build import build
from vlink.scenario import bundled_scenario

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


class Timers:
    """Wraps methods of live objects with accumulating timers (per step lists)."""

    def __init__(self) -> None:
        self.current: dict[str, float] = defaultdict(float)
        self.steps: list[dict[str, float]] = []

    def wrap(self, owner: Any, attribute: str, part: str) -> None:
        function = getattr(owner, attribute)
        current = self.current

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                current[part] += time.perf_counter() - start

        setattr(owner, attribute, timed)

    def end_step(self) -> None:
        self.steps.append(dict(self.current))
        self.current.clear()


def breakdown_run(case: str, method: str, steps: int | None) -> dict[str, np.ndarray]:
    built = build(scenario_of(case, steps), method)
    simulation, controller = built.simulation, built.controller
    timers = Timers()
    for camera in simulation.sensor.cameras:
        timers.wrap(camera, "measure", "sense")
    state = controller.state
    timers.wrap(state, "update", "state")
    if state.distances is not None:
        timers.wrap(state.distances, "update", "distances")
    timers.wrap(controller.stack, "build", "assembly")
    if method == "paper":
        timers.wrap(controller, "_solve_paper", "paper")
    if method == "priority":
        timers.wrap(controller._priority, "solve", "solve")
    elif method == "hqp":
        timers.wrap(controller._qp, "solve", "solve")
    original_paper_law = controller_module.paper_law_unchecked

    def timed_paper_law(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return original_paper_law(*args, **kwargs)
        finally:
            timers.current["solve"] += time.perf_counter() - start

    controller_module.paper_law_unchecked = timed_paper_law
    try:
        totals = []
        for k in range(simulation.steps):
            record = simulation.step(k)
            totals.append(record["step_time"])
            timers.end_step()
    finally:
        controller_module.paper_law_unchecked = original_paper_law
    parts = {name: np.array([step.get(name, 0.0) for step in timers.steps]) for name in
             ("sense", "state", "distances", "assembly", "solve")}
    total = np.array(totals)
    if method == "paper":
        # The paper step assembles its rows inside Controller._solve_paper (no stack.build).
        parts["assembly"] = np.array([step.get("paper", 0.0) for step in timers.steps]) - parts["solve"]
    kinematics = parts["state"] - parts["distances"]
    other = total - parts["sense"] - parts["state"] - parts["assembly"] - parts["solve"]
    return {
        "total": total,
        "sense": parts["sense"],
        "kinematics": kinematics,
        "distances": parts["distances"],
        "assembly": parts["assembly"],
        "solve": parts["solve"],
        "other": other,
    }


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
