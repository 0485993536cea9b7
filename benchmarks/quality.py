"""What each law buys: quality on a seeded family of random obstacle fields.

Each seed is samm-visibility (Samm follows a target walking 0.15 m/s past the robot,
1.6 m away) with its pillar replaced by a random field of 3-6 obstacles (spheres,
boxes, capsules, vertical pillars) placed around the target's path and the line of
sight, none within 0.25 m of the path or the camera. Every law runs every seed; the
runs go through :mod:`vlink.bench` (Dask, resumable, one row per run), so the same
rows could come from ``vlink bench sweep``.

Per law: visible fraction, minimum line-of-sight and robot clearance, range and
bearing error, joint-limit violations, command roughness (RMS of the command's change
per step / dt); a table of medians and quartiles over the seeds and box plots.

Usage::

    python benchmarks/quality.py                   # 100 seeds x 3 laws, 6 s each
    python benchmarks/quality.py --seeds 20 --duration 14
    python benchmarks/quality.py --short --out /tmp/x    # 2 seeds, 0.3 s (the tests)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as common  # noqa: E402

from vlink.scenario import bundled_scenario  # noqa: E402
from vlink.bench.results import ResultsFile
from vlink.bench.config import RunSpec
from vlink.bench.summary import plot_summary
from vlink.bench.engine import run_specs

SECTION = "## Quality on random obstacle fields"
METRICS = ("visible_fraction", "min_los_clearance", "min_robot_clearance", "range_rms_error", "bearing_rms",
           "max_joint_limit_violation", "collisions", "command_roughness")
CAMERA = np.array([0.599, 0.0, 1.104])  # samm-visibility's camera at q0 [m]


def obstacle_field(seed: int, duration: float) -> list[dict[str, Any]]:
    """3-6 random obstacles around the target's path (from samm-visibility's target)."""
    scenario = bundled_scenario("samm-visibility")
    start = np.array(scenario.target.start, dtype=float)
    velocity = np.array(scenario.target.velocity, dtype=float)
    path = [start + velocity * t for t in np.linspace(0.0, duration, 30)]
    rng = np.random.default_rng(10_000 + seed)
    obstacles: list[dict[str, Any]] = []
    count = int(rng.integers(3, 7))
    attempts = 0
    while len(obstacles) < count and attempts < 500:
        attempts += 1
        # Somewhere on a line of sight: a fraction of the way from the camera to a path point.
        point = path[int(rng.integers(len(path)))]
        centre = CAMERA + rng.uniform(0.35, 0.85) * (point - CAMERA) + rng.normal(0.0, 0.25, 3)
        kind = ("sphere", "box", "capsule", "cylinder")[int(rng.integers(4))]
        size = float(rng.uniform(0.05, 0.15))
        clearance = 0.25 + (size if kind != "cylinder" else size)
        if min(np.linalg.norm(centre - p) for p in path) < clearance or np.linalg.norm(centre - CAMERA) < 0.5:
            continue
        if np.hypot(centre[0], centre[1]) < 0.31 + size + 0.15:  # the base
            continue
        # The first line of sight is free (the camera sees the target at t = 0); later
        # ones may be cut: that is the test.
        if kind != "cylinder" and _segment_distance(centre, CAMERA, start) < 2 * size + 0.15:
            continue
        entry: dict[str, Any] = {"shape": kind, "name": f"obstacle_{len(obstacles)}"}
        if kind == "sphere":
            entry.update(radius=size, position=centre.tolist())
        elif kind == "box":
            entry.update(size=[2 * size] * 3, position=centre.tolist(), rpy=[0.0, 0.0, float(rng.uniform(0, 3))])
        elif kind == "capsule":
            entry.update(radius=0.5 * size, length=4 * size, position=centre.tolist(),
                         rpy=[float(a) for a in rng.uniform(-1.5, 1.5, 3)])
        else:  # a vertical pillar, floor to 2 m: it must not stand on the path either
            centre[2] = 1.0
            if min(np.hypot(*(centre - p)[:2]) for p in path) < 0.25 + size:
                continue
            if _segment_distance(centre, CAMERA, start, planar=True) < size + 0.15:
                continue
            entry.update(radius=size, length=2.0, position=centre.tolist())
        obstacles.append(entry)
    return obstacles


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray, planar: bool = False) -> float:
    """Distance from ``point`` to the segment a-b (in the x-y plane with ``planar``)."""
    if planar:
        point, a, b = point[:2], a[:2], b[:2]
    ab = b - a
    t = float(np.clip(np.dot(point - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(point - (a + t * ab)))


def specs(seeds: int, duration: float) -> list[RunSpec]:
    runs = []
    for seed in range(seeds):
        overrides = {"obstacles": obstacle_field(seed, duration)}
        for method in common.METHODS:
            runs.append(RunSpec("samm-visibility", method, seed, "samm-random-field", {}, overrides,
                                duration))
    return runs


def table(rows: list[dict[str, Any]]) -> str:
    headers = ["law", "runs", "errors", *[f"{m}" for m in METRICS]]
    body = []
    for method in common.METHODS:
        group = [row for row in rows if row["method"] == method]
        ok = [row for row in group if row["status"] == "ok"]
        cells: list[Any] = [method, len(group), len(group) - len(ok)]
        for metric in METRICS:
            values = np.array([float(r[metric]) for r in ok if r.get(metric) is not None], dtype=float)
            values = values[np.isfinite(values)]
            if values.size == 0:
                cells.append("-")
                continue
            q1, median, q3 = np.percentile(values, [25, 50, 75])
            cells.append(f"{common.fmt(median)} [{common.fmt(q1)}, {common.fmt(q3)}]")
        body.append(cells)
    return common.markdown_table(headers, body)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="2 seeds of 0.3 s, threads (for the tests)")
    parser.add_argument("--seeds", type=int, help="number of seeds (default 100; short 2)")
    parser.add_argument("--duration", type=float, help="seconds of each run (default 6; short 0.3)")
    parser.add_argument("--out", type=Path, help="folder for the rows, table and plots (default benchmarks/results)")
    parser.add_argument("--readme", type=Path, help="markdown file whose section to (re)write (default "
                        "benchmarks/README.md, or OUT/README.md with --out)")
    parser.add_argument("--scheduler", help="address of a Dask scheduler (default: a LocalCluster)")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    parser.add_argument("--fresh", action="store_true", help="ignore rows of an earlier run (else resume)")
    args = parser.parse_args(argv)
    out, readme = common.output_paths(args.out, args.readme)
    seeds = args.seeds or (2 if args.short else 100)
    duration = args.duration or (0.3 if args.short else 6.0)
    folder = out / "quality"
    results = ResultsFile(folder, "csv")
    if args.fresh and results.path.exists():
        results.path.unlink()
    runs = specs(seeds, duration)
    ran, skipped, failed = run_specs(runs, results, scheduler=args.scheduler, workers=args.workers,
                                     processes=not args.short, progress=sys.stderr.isatty())
    wanted = {spec.run_id for spec in runs}
    rows = [row for row in results.rows() if row["run_id"] in wanted]
    plots = plot_summary(rows, METRICS, folder)
    # One figure of all box plots side by side is easier to read in the README.
    combined = _combined_plot(rows, out / "quality_boxplots.png")
    text = "\n".join([
        f"`python benchmarks/quality.py{' --short' if args.short else ''}`: {seeds} seeds x 3 laws, "
        f"{duration:g} s each (samm-visibility with its pillar replaced by 3-6 random obstacles around the "
        "target's path and the line of sight; rows in `results/quality/results.csv`). Median [quartiles] over the "
        "seeds. min clearances in [m] (<= 0: the line of sight was cut / a link touched), range error and "
        "bearing RMS in [m] and [rad], collisions in steps, command roughness in [rad/s^2].",
        "",
        f"Machine: {common.machine()}. This call: {ran} runs ({failed} failed), {skipped} taken from an earlier run.",
        "",
        table(rows),
        "",
        f"![quality box plots]({common.relative_path(combined, readme.parent)})",
        "",
    ])
    common.publish(out, readme, "quality", SECTION, text, rows, default=str)
    print(text)
    _ = plots
    return 0


def _combined_plot(rows: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 4, figsize=(13, 6))
    for axis, metric in zip(axes.ravel(), METRICS):
        data = []
        for method in common.METHODS:
            values = [float(r[metric]) for r in rows if r["method"] == method and r["status"] == "ok"
                      and r.get(metric) is not None and np.isfinite(float(r[metric]))]
            data.append(values or [np.nan])
        axis.boxplot(data)
        axis.set_xticks([1, 2, 3], list(common.METHODS))
        axis.set_title(metric, fontsize=9)
        axis.grid(True, axis="y", alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


if __name__ == "__main__":
    sys.exit(main())
