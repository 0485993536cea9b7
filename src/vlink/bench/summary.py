r"""A sweep's summary: a table of medians and box plots per metric."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from vlink.bench.config import DEFAULT_SUMMARY


# -- summary -----------------------------------------------------------------------------------
def group_rows(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str, str], list[Mapping[str, Any]]]:
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        key = (str(row["scenario"]), str(row.get("params") or "{}"), str(row["method"]))
        groups.setdefault(key, []).append(row)
    return groups


def summarize(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str] = DEFAULT_SUMMARY) -> str:
    """A markdown table: per scenario, varied values and method, the runs, failures,
    and the median (min..max) of each metric over the seeds."""
    import numpy as np

    header = ["scenario", "params", "method", "runs", "errors", *(f"{m} median (min..max)" for m in metrics)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":---"] * 3 + ["---:"] * (len(header) - 3)) + "|"]
    for (scenario, params, method), group in sorted(group_rows(rows).items()):
        ok = [row for row in group if row.get("status") == "ok"]
        cells = [scenario, "" if params == "{}" else params, method, str(len(group)), str(len(group) - len(ok))]
        for metric in metrics:
            values = np.array([float(row[metric]) for row in ok if row.get(metric) is not None], dtype=float)
            values = values[np.isfinite(values)]
            cells.append("-" if values.size == 0 else
                         f"{np.median(values):.4g} ({values.min():.4g}..{values.max():.4g})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# What each summarised metric is, with its unit, for the box plots' titles and axes.
METRIC_LABELS: dict[str, tuple[str, str]] = {
    "visible_fraction": ("share of steps with the target measured", ""),
    "min_los_clearance": ("least line-of-sight clearance", "m"),
    "min_robot_clearance": ("least robot clearance", "m"),
    "range_rms_error": ("RMS range error", "m"),
    "bearing_rms": ("RMS bearing", "rad"),
    "max_joint_limit_violation": ("largest joint-limit violation", "rad or m"),
    "command_roughness": ("command roughness (RMS command change)", "rad/s^2"),
    "step_time_us_median": ("median time per step", "us"),
    "step_time_us_p95": ("95th percentile of the time per step", "us"),
    "collisions": ("steps with a collision", "steps"),
    "final_range": ("range at the end", "m"),
    "occluded_steps": ("steps with the line of sight blocked", "steps"),
}


def plot_summary(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], folder: Path) -> list[Path]:
    """One box plot per metric: a box per (scenario, params, method) over the seeds, with
    the metric's name and unit on the axis and the seed count in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted(group_rows([row for row in rows if row.get("status") == "ok"]).items())
    files = []
    for metric in metrics:
        labels, data = [], []
        for (scenario, params, method), group in groups:
            values = [float(row[metric]) for row in group if row.get(metric) is not None
                      and math.isfinite(float(row[metric]))]
            if values:
                labels.append(f"{method}\n{scenario}" + ("" if params == "{}" else f"\n{params}"))
                data.append(values)
        if not data:
            continue
        name, unit = METRIC_LABELS.get(metric, (metric.replace("_", " "), ""))
        figure, axes = plt.subplots(figsize=(max(4.5, 1.3 * len(data) + 1.8), 4.0))
        axes.boxplot(data)
        axes.set_xticks(range(1, len(labels) + 1), labels, fontsize=7, rotation=20, ha="right")
        axes.set_ylabel(f"{metric} [{unit}]" if unit else metric)
        seeds = sorted({len(values) for values in data})
        counts = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        axes.set_title(f"{name}: {counts} runs a box", fontsize=9)
        axes.grid(True, axis="y", alpha=0.3)
        figure.tight_layout()
        path = Path(folder) / f"{metric}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        files.append(path)
    return files
