"""The hqp solve on samm-visibility's stacks: the ProxSuite cascade against backend "daqp".

The stacks are recorded from a closed-loop samm-visibility run under ``hqp`` (the
levels and hard bounds of every step, read from ``Controller.last_command`` and
``Controller.bounds``); then each backend solves all of them, in turn, one backend
after the other per repeat, in one process (so a drift of the machine falls on
both). Thread CPU time of each solve; median and p95 per repeat, the median over 3
repeats, and the ratio cascade / daqp per repeat. For "daqp" also how often the
certificate sent the stack to the cascade (``Solution.backend == "daqp->proxsuite"``),
the largest difference of the answers, and DAQP's own time (``Solution.backend_time``).

Usage::

    python benchmarks/hqp_backends.py                  # the whole run (every 4th stack), README section
    python benchmarks/hqp_backends.py --short --out /tmp/x
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

from vlink.scenario import bundled_scenario  # noqa: E402
from vlink.scenario.build import build  # noqa: E402
from vlink.solvers.solver import make_solver  # noqa: E402

SECTION = "## hqp backends: the ProxSuite cascade and DAQP's hierarchy"
BACKENDS = ("proxsuite", "daqp")
REPEATS = 3


def record(steps: int | None, every: int = 1) -> list[tuple[list[Any], tuple[np.ndarray, np.ndarray], int]]:
    """The levels, bounds and size of every ``every``-th step of a samm-visibility hqp run
    (``steps`` steps; ``None``: the whole 14 s run). The whole run matters: in its first
    3 s no inequality is active and the cascade solves every level in closed form, later
    it needs QPs (about 3 a step), where DAQP's one hierarchy pays."""
    scenario = bundled_scenario("samm-visibility")
    if steps is not None:
        scenario = scenario.with_overrides(duration=0.01 * (steps + 2))
    built = build(scenario, "hqp")
    stacks = []
    total = built.simulation.steps if steps is None else min(steps, built.simulation.steps)
    for k in range(total):
        built.simulation.step(k)
        if k % every:
            continue
        command = built.controller.last_command
        controller = built.controller
        stacks.append((list(command.levels), controller.bounds(controller.state.q), controller.state.nv))
    return stacks


def run(steps: int | None, every: int = 1) -> dict[str, Any]:
    stacks = record(steps, every)
    solvers = {name: make_solver("hqp", backend=name) for name in BACKENDS}
    times: dict[str, list[np.ndarray]] = {name: [] for name in BACKENDS}
    answers: dict[str, list[np.ndarray]] = {name: [] for name in BACKENDS}
    paths: dict[str, int] = {}
    daqp_time: list[float] = []
    for repeat in range(REPEATS):
        for name, solver in solvers.items():
            solver.reset()
            spent = []
            for levels, bounds, n in stacks:
                start = time.thread_time()
                solution = solver.solve(levels, bounds=bounds, n=n)
                spent.append(time.thread_time() - start)
                if repeat == 0:
                    answers[name].append(solution.x)
                    if name == "daqp":
                        paths[str(solution.backend)] = paths.get(str(solution.backend), 0) + 1
                        if solution.backend_time is not None:
                            daqp_time.append(solution.backend_time)
            times[name].append(np.array(spent))
    difference = max(float(np.abs(a - b).max()) for a, b in zip(answers["proxsuite"], answers["daqp"]))
    rows = {}
    for name in BACKENDS:
        stats = [common.stats_us(t) for t in times[name]]
        rows[name] = {"median_us": float(np.median([s[0] for s in stats])), "p95_us": float(np.median([s[1] for s in stats])),
                      "repeats_median_us": [s[0] for s in stats]}
    ratios = [float(np.median(a) / np.median(b)) for a, b in zip(times["proxsuite"], times["daqp"])]
    return {"machine": common.machine(), "stacks": len(stacks), "every": every, "whole_run": steps is None, "rows": rows, "ratio_per_repeat": ratios,
            "ratio_median": float(np.median(ratios)), "paths": paths, "max_abs_difference": difference,
            "daqp_own_median_us": 1e6 * float(np.median(daqp_time)) if daqp_time else None}


def report(result: dict[str, Any], short: bool) -> str:
    rows = result["rows"]
    fallbacks = result["paths"].get("daqp->proxsuite", 0)
    table = common.markdown_table(
        ["backend", "solve median [us]", "solve p95 [us]", "medians of the 3 repeats [us]"],
        [[name, rows[name]["median_us"], rows[name]["p95_us"],
          ", ".join(common.fmt(v) for v in rows[name]["repeats_median_us"])] for name in BACKENDS],
    )
    ratios = ", ".join(f"{r:.2f}" for r in result["ratio_per_repeat"])
    lines = [
        f"`python benchmarks/hqp_backends.py{' --short' if short else ''}` on {result['machine']}.",
        "",
        f"{result['stacks']} stacks recorded from a samm-visibility `hqp` run (12 variables, 5 levels; "
        + (f"every {result['every']}th step of the whole 14 s run, whose first 3 s need no QP" if result["whole_run"]
           else "its first steps") + "), each solved "
        "by `make_solver(\"hqp\", backend=...)`; thread CPU time of `solve`, median and p95 per repeat, the median "
        f"of {REPEATS} repeats.",
        "",
        table,
        "",
        f"- ratio proxsuite / daqp per repeat: {ratios} (median {result['ratio_median']:.2f})",
        f"- daqp paths: {result['paths']} ({fallbacks} fallbacks to the cascade of {result['stacks']})",
        f"- largest |x_daqp - x_proxsuite|: {result['max_abs_difference']:.2g}",
        f"- DAQP's own time per solve (one call, a second only where the certificate refuses the first; "
        f"`Solution.backend_time`), median: "
        f"{common.fmt(result['daqp_own_median_us'])} us",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few steps (for the tests)")
    parser.add_argument("--out", type=Path, help="folder for hqp_backends.md/json (default benchmarks/results)")
    parser.add_argument("--readme", type=Path, help="markdown file whose section to (re)write (default "
                        "benchmarks/README.md, or OUT/README.md with --out)")
    args = parser.parse_args(argv)
    out, readme = common.output_paths(args.out, args.readme)
    result = run(10) if args.short else run(None, every=4)  # the whole run: 350 of its 1400 stacks
    text = report(result, args.short)
    print(text)
    common.publish(out, readme, "hqp_backends", SECTION, text, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
