r"""Sweeps: a grid of scenarios x methods x seeds (x varied keys) run on Dask.

``vlink bench sweep CONFIG`` (or :func:`run_sweep`) expands a TOML config into runs,
sends them to a ``dask.distributed`` cluster (a :class:`~dask.distributed.LocalCluster`
on this machine by default, or an existing scheduler by address), and appends one
row per run to the results file as each run finishes. A rerun with the same output
skips every run already in the file with status ``ok`` (resumable: stop it, start it
again); runs that failed are tried again. At the end it writes a summary table and
box plots.

Dask is a benchmark-only dependency: this module imports it when a sweep runs, and
says ``pip install "vlink[bench]"`` when it is missing.

Config keys (every other key is an error naming it)::

    name = "demo"                 # optional; default: the file's stem
    scenarios = ["samm-visibility", "my/scene.toml"]   # required: bundled names or
                                  # paths (relative to the config file)
    methods = ["paper", "priority", "hqp"]   # default: all three
    seeds = 3                     # 3 -> [0, 1, 2]; or a list [0, 5, 7]; default [0].
                                  # Sets each run's scenario `seed` (sensor noise).
    duration = 2.0                # [s], optional: shortens/lengthens every scenario
    output = "sweep-demo"         # results folder, relative to the config file;
                                  # default "<name>-sweep" beside it
    format = "auto"               # "csv" | "parquet" | "auto" (parquet if pyarrow
                                  # is installed, else csv)
    workers = 2                   # LocalCluster workers (ignored with --scheduler)
    threads_per_worker = 1
    summary_metrics = ["visible_fraction", "min_los_clearance", "range_rms_error",
                       "step_time_us_median"]   # columns of the summary and plots

    [overrides]                   # dotted scenario keys set in every run
    "sensor.noise" = [0.01, 0.005, 0.005]

    [vary]                        # dotted scenario keys: one grid axis per key
    "tasks[1].influence" = [0.3, 0.4, 0.5]

Output folder: ``results.csv`` (or ``results.parquet``, with one part file per run
under ``parts/`` while the sweep runs), ``summary.md``, ``<metric>.png``.

A row holds ``run_id`` (a hash of the run's inputs), ``scenario``, ``method``,
``seed``, ``params`` (the varied keys, JSON), ``status`` (``ok`` or ``error``),
``error``, ``wall_time_s`` and the metrics of :func:`vlink.compute_metrics`
(``step_time_us`` as ``step_time_us_median`` and ``step_time_us_p95``), and
``command_roughness`` (:func:`command_roughness`).
"""

from __future__ import annotations

from .config import (
    COLUMNS,
    CONFIG_KEYS,
    DEFAULT_SUMMARY,
    FORMATS,
    INSTALL_HINT,
    KEY_COLUMNS,
    METHODS,
    METRIC_COLUMNS,
    BenchDependencyMissing,
    RunSpec,
    SweepConfig,
    SweepConfigError,
    check_overrides,
    has_pyarrow,
    load_sweep_config,
    load_sweep_scenario,
    parse_sweep_config,
)
from .engine import (
    SweepResult,
    dask_distributed,
    run_specs,
    run_sweep,
)
from .results import (
    ResultsFile,
    arrow_schema,
    parse_row,
)
from .run import (
    command_roughness,
    flatten_metrics,
    run_one,
)
from .summary import (
    group_rows,
    plot_summary,
    summarize,
)

__all__ = [
    "arrow_schema",
    "BenchDependencyMissing",
    "check_overrides",
    "COLUMNS",
    "command_roughness",
    "CONFIG_KEYS",
    "dask_distributed",
    "DEFAULT_SUMMARY",
    "flatten_metrics",
    "FORMATS",
    "group_rows",
    "has_pyarrow",
    "INSTALL_HINT",
    "KEY_COLUMNS",
    "load_sweep_config",
    "load_sweep_scenario",
    "METHODS",
    "METRIC_COLUMNS",
    "parse_row",
    "parse_sweep_config",
    "plot_summary",
    "ResultsFile",
    "run_one",
    "run_specs",
    "run_sweep",
    "RunSpec",
    "summarize",
    "SweepConfig",
    "SweepConfigError",
    "SweepResult",
]
