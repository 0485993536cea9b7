"""Per-step cost of paper, priority and hqp: medians, p95, a breakdown, the floor, scaling.

One control step is what ``Simulation.step`` times: sense (the simulated camera, its
occlusion test), the state update (kinematics, distances), the assembly of the levels
and the solve; logging is not in it. The three laws run alternately (one step of each
in turn) in one process, so a drift of the machine falls on all of them alike.

- main table: planar3 (planar-visibility, 1 obstacle), samm (samm-visibility's 5-level
  stack, 1 virtual link, 5 obstacles), and a large model (TIAGo without hand on an
  omnidirectional base, 15 DOF, camera ``xtion_rgb_optical_frame``) with the same stack;
- breakdown: the same scenes again with each phase wrapped (a separate run: the
  wrappers cost a little);
- floor: the compiled calls the step made, replayed and timed alone (Pinocchio
  kinematics, one ``coal.distance`` per narrow-phase pair, one ``np.linalg.solve`` per
  level for the closed forms, ProxSuite's own ``run_time`` for hqp), and each law's
  ratio to it;
- scaling on samm: obstacles 1 -> 1024 (4 near the line of sight, the rest 4-20 m
  away), virtual links 1 -> 4 (camera, camera_left, camera_right, flange, all on
  the one target), levels 2 -> 5.

Usage::

    python benchmarks/step_cost.py                 # full run: tables, plots, README section
    python benchmarks/step_cost.py --short --out /tmp/x   # a few steps (the tests)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

from vlink.scenario.build import build  # noqa: E402

SECTION = "## Per-step cost of the three laws"
OBSTACLES = (1, 4, 16, 64, 256, 1024)
LINKS = (1, 2, 3, 4)
LEVELS = (2, 3, 4, 5)
PHASES = ("sense", "kinematics", "distances", "assembly", "solve", "other")


def _duration(steps: int, warmup: int) -> float:
    return 0.01 * (steps + warmup + 2)


def main_rows(steps: int, warmup: int, breakdown_steps: int) -> list[dict[str, Any]]:
    rows = []
    duration = _duration(max(steps, breakdown_steps), warmup)
    scenes = {
        "planar3": lambda m: common.planar_scene(m, duration=duration),
        "samm": lambda m: common.spatial_scene("samm", obstacles=5, method=m, duration=duration),
        "tiago (large)": lambda m: common.spatial_scene("large", obstacles=5, method=m, duration=duration),
    }
    for robot, scene in scenes.items():
        builts = {m: build(scene(m), m) for m in common.METHODS}
        times = common.run_alternating(builts, steps, warmup)
        nv = builts["hqp"].chain.model.nv
        for method in common.METHODS:
            median, p95 = common.stats_us(times[method])
            parts, floor, counts = common.instrumented(build(scene(method), method), breakdown_steps, warmup)
            rows.append(dict(robot=robot, method=method, nv=int(nv), median_us=median, p95_us=p95,
                             breakdown_us=parts, floor_us=floor, counts=counts, ratio=median / floor["total"]))
            print(f"{robot:14s} {method:8s} median {median:7.0f} us  p95 {p95:7.0f} us  floor {floor['total']:6.0f} us"
                  f"  ratio {median / floor['total']:5.1f}", flush=True)
    return rows


def scaling(kind: str, values: tuple[int, ...], steps: int, warmup: int) -> list[dict[str, Any]]:
    rows = []
    duration = _duration(steps, warmup)
    for value in values:
        if kind == "obstacles":
            builts = {m: build(common.spatial_scene("samm", obstacles=value, method=m, duration=duration), m)
                      for m in common.METHODS}
        elif kind == "links":
            builts = {m: common.build_links(common.spatial_scene("samm", obstacles=5, method=m, duration=duration),
                                            value, m) for m in common.METHODS}
        else:
            builts = {m: build(common.spatial_scene("samm", obstacles=5, levels=value, method=m, duration=duration), m)
                      for m in common.METHODS}
        times = common.run_alternating(builts, steps, warmup)
        row: dict[str, Any] = {kind: value}
        for method in common.METHODS:
            row[method] = common.stats_us(times[method])
        rows.append(row)
        print(f"{kind} {value:5d}: " + "  ".join(f"{m} {row[m][0]:7.0f} us" for m in common.METHODS), flush=True)
    return rows


def plot_scaling(rows: list[dict[str, Any]], kind: str, path: Path, log_x: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(5.5, 3.6))
    x = [row[kind] for row in rows]
    for method in common.METHODS:
        medians = [row[method][0] for row in rows]
        p95 = [row[method][1] for row in rows]
        line, = axes.plot(x, medians, "o-", label=f"{method} median")
        axes.plot(x, p95, ":", color=line.get_color(), label=f"{method} p95")
    if log_x:
        axes.set_xscale("log", base=2)
    axes.set_yscale("log")
    axes.set_xlabel({"obstacles": "obstacles (4 near, the rest 4-20 m away)", "links": "virtual links",
                     "levels": "priority levels"}[kind])
    axes.set_ylabel("step time [us]")
    axes.set_title(f"samm: step cost against {kind}")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_breakdown(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7.5, 3.8))
    labels = [f"{row['robot']}\n{row['method']}" for row in rows]
    bottom = np.zeros(len(rows))
    for phase in PHASES:
        values = np.array([max(row["breakdown_us"][phase], 0.0) for row in rows])
        axes.bar(labels, values, bottom=bottom, label=phase)
        bottom += values
    axes.plot(labels, [row["floor_us"]["total"] for row in rows], "k_", markersize=18, mew=2, label="floor")
    axes.set_ylabel("median time per step [us]")
    axes.set_title("Where a step's time goes (instrumented run), and its floor")
    axes.tick_params(axis="x", labelsize=7)
    axes.legend(fontsize=7, ncol=4)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def report(main: list[dict[str, Any]], curves: dict[str, list[dict[str, Any]]], short: bool, steps: int,
           plots: dict[str, str]) -> str:
    lines = [
        f"`python benchmarks/step_cost.py{' --short' if short else ''}`: one control step as `Simulation.step` "
        "times it (sense + state update + assembly + solve; no logging), the three laws stepped alternately in "
        f"one process, {steps} steps each after a warm-up. Times in microseconds.",
        "",
        f"Machine: {common.machine()}.",
        "",
        "Breakdown (a second, instrumented run; medians per phase): *sense* the simulated camera with its "
        "occlusion test, *kinematics* `State.update` without the distances, *distances* `DistanceQuery.update`, "
        "*assembly* building the levels (paper: the rows of eqs. 3, 6), *solve* the law, *other* bounds and "
        "scaling. *Floor*: the same step's compiled calls replayed alone (Pinocchio kinematics and point "
        "Jacobians, one `coal.distance` per narrow-phase pair, one `np.linalg.solve` per level for the closed "
        "forms, ProxSuite's own `run_time` for hqp); *ratio* = median / floor.",
        "",
    ]
    headers = ["robot", "method", "nv", "median", "p95", *PHASES, "floor", "ratio", "Coal pairs", "QPs"]
    table = []
    for row in main:
        b = row["breakdown_us"]
        table.append([row["robot"], row["method"], row["nv"], row["median_us"], row["p95_us"],
                      *(b[p] for p in PHASES), row["floor_us"]["total"], row["ratio"],
                      row["counts"]["coal_pairs"], row["counts"]["qp_calls"]])
    lines += [common.markdown_table(headers, table, "ll" + "r" * (len(headers) - 2)), ""]
    lines += ["Floor parts (kinematics / distances / solve):", ""]
    lines += [common.markdown_table(["robot", "method", "kinematics", "distances", "solve", "floor"], [
        [row["robot"], row["method"], row["floor_us"]["kinematics"], row["floor_us"]["distances"],
         row["floor_us"]["solve"], row["floor_us"]["total"]] for row in main], "llrrrr"), ""]
    for kind, rows in curves.items():
        lines += [f"Scaling on samm against {kind} (median / p95):", ""]
        lines += [common.markdown_table([kind, *common.METHODS], [
            [row[kind], *(f"{row[m][0]:.0f} / {row[m][1]:.0f}" for m in common.METHODS)] for row in rows]), ""]
    if "obstacles" in curves:
        rows = {row["obstacles"]: row for row in curves["obstacles"]}
        if 16 in rows and 1024 in rows:
            ratios = ", ".join(f"{m} {rows[1024][m][0] / rows[16][m][0]:.2f}" for m in common.METHODS)
            lines += [f"1024 obstacles against 16 (median ratio; target <= 2): {ratios}.", ""]
    samm = {row["method"]: row for row in main if row["robot"] == "samm"}
    if samm:
        lines += [
            "Targets on samm with 5 obstacles: paper and priority < 50 us, hqp < 100 us per step. Measured: "
            + ", ".join(f"{m} {samm[m]['median_us']:.0f} us ({samm[m]['median_us'] / (100 if m == 'hqp' else 50):.0f}x "
                        "the target)" for m in common.METHODS) + ".",
            "",
        ]
    lines += [" ".join(f"![{name}]({path})" for name, path in plots.items()), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="a few steps and fewer points (for the tests)")
    parser.add_argument("--out", type=Path, help="folder for plots, step_cost.md/json (default benchmarks/results)")
    parser.add_argument("--readme", type=Path,
                        help="markdown file whose section to (re)write (default benchmarks/README.md, or "
                             "OUT/README.md with --out)")
    parser.add_argument("--steps", type=int, help="timed steps per scene (default 300; short 6)")
    args = parser.parse_args(argv)
    out, readme = common.output_paths(args.out, args.readme)
    steps = args.steps or (6 if args.short else 300)
    warmup = 2 if args.short else 10
    start = time.perf_counter()
    main = main_rows(steps, warmup, breakdown_steps=max(4, steps // 3))
    curves = {
        "obstacles": scaling("obstacles", (1, 16) if args.short else OBSTACLES, steps, warmup),
        "links": scaling("links", (1, 2) if args.short else LINKS, steps, warmup),
        "levels": scaling("levels", (2, 5) if args.short else LEVELS, steps, warmup),
    }
    plots = {}
    for kind, rows in curves.items():
        path = out / f"step_cost_{kind}.png"
        plot_scaling(rows, kind, path, log_x=kind == "obstacles")
        plots[kind] = path
    path = out / "step_cost_breakdown.png"
    plot_breakdown(main, path)
    plots["breakdown"] = path
    relative = {name: common.relative_path(path, readme.parent) for name, path in plots.items()}
    text = report(main, curves, args.short, steps, relative)
    (out / "step_cost.md").write_text(f"{SECTION}\n\n{report(main, curves, args.short, steps, {n: p.name for n, p in plots.items()})}")
    (out / "step_cost.json").write_text(json.dumps({"main": main, "curves": curves, "machine": common.machine()},
                                                   indent=1, default=float))
    common.write_section(readme, SECTION, text)
    print(f"step_cost: {time.perf_counter() - start:.0f} s; tables in {out / 'step_cost.md'} and {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
