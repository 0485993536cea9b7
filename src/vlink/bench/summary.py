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


def plot_summary(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], folder: Path) -> list[Path]:
    """One box plot per metric: a box per (scenario, params, method) over the seeds."""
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
                labels.append(f"{scenario}\n{method}" + ("" if params == "{}" else f"\n{params}"))
                data.append(values)
        if not data:
            continue
        figure, axes = plt.subplots(figsize=(max(4.0, 1.1 * len(data) + 1.5), 3.6))
        axes.boxplot(data)
        axes.set_xticks(range(1, len(labels) + 1), labels, fontsize=6)
        axes.set_ylabel(metric)
        axes.grid(True, axis="y", alpha=0.3)
        figure.tight_layout()
        path = Path(folder) / f"{metric}.png"
        figure.savefig(path, dpi=100)
        plt.close(figure)
        files.append(path)
    return files
