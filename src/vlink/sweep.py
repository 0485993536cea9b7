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

import csv
import hashlib
import itertools
import json
import math
import time
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .exceptions import VlinkError

METHODS = ("paper", "priority", "hqp")
FORMATS = ("auto", "csv", "parquet")
CONFIG_KEYS = (
    "name", "scenarios", "methods", "seeds", "duration", "output", "format", "workers", "threads_per_worker",
    "summary_metrics", "overrides", "vary",
)
KEY_COLUMNS = ("run_id", "scenario", "method", "seed", "params", "status", "error", "wall_time_s")
METRIC_COLUMNS = (
    "steps", "dt", "visible_fraction", "occluded_steps", "min_los_clearance", "min_robot_clearance", "collisions",
    "final_range", "final_bearing", "range_rms_error", "bearing_rms", "max_closure_error",
    "max_joint_limit_violation", "step_time_us_median", "step_time_us_p95", "command_roughness",
)
COLUMNS = KEY_COLUMNS + METRIC_COLUMNS
DEFAULT_SUMMARY = ("visible_fraction", "min_los_clearance", "min_robot_clearance", "range_rms_error",
                   "max_joint_limit_violation", "step_time_us_median")
INSTALL_HINT = 'pip install "vlink[bench]"'


class SweepConfigError(VlinkError, ValueError):
    """A sweep config is malformed or holds a bad value.

    Attributes:
        path: The config file.
        key: The key at fault ("" for the file itself).
        value: The offending value.
        allowed: What would have been accepted.
    """

    def __init__(self, path: str, key: str, value: Any, allowed: str) -> None:
        self.path, self.key, self.value, self.allowed = str(path), key, value, allowed
        where = f"key {key!r}" if key else "file"
        super().__init__(f"{self.path}: {where}: got {value!r}; allowed: {allowed}")


class BenchDependencyMissing(VlinkError, ImportError):
    """A benchmark-only dependency (dask.distributed, pyarrow) is not installed."""

    def __init__(self, module: str, hint: str = INSTALL_HINT) -> None:
        self.module = module
        super().__init__(f"{module} is needed for sweeps and is not installed; install it with: {hint}")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a scenario (bundled name or path), method, seed, overrides.

    ``params`` are the varied keys (also applied as overrides); ``overrides`` the
    keys common to the sweep. ``label`` names the scenario in the results.
    """

    scenario: str
    method: str
    seed: int
    label: str
    params: Mapping[str, Any] = field(default_factory=dict)
    overrides: Mapping[str, Any] = field(default_factory=dict)
    duration: float | None = None

    @property
    def run_id(self) -> str:
        """A stable hash of everything that defines the run."""
        text = json.dumps([self.scenario, self.method, self.seed, dict(self.params), dict(self.overrides),
                           self.duration], sort_keys=True, default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep config (see the module docstring for the keys)."""

    path: Path
    name: str
    scenarios: tuple[str, ...]
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    duration: float | None
    output: Path
    format: str
    workers: int
    threads_per_worker: int
    summary_metrics: tuple[str, ...]
    overrides: Mapping[str, Any]
    vary: Mapping[str, tuple[Any, ...]]

    def runs(self) -> list[RunSpec]:
        """Every run of the grid, scenarios outermost, then varied keys, methods, seeds."""
        keys = list(self.vary)
        combos = list(itertools.product(*(self.vary[key] for key in keys))) if keys else [()]
        runs = []
        for scenario in self.scenarios:
            label = Path(scenario).stem if scenario.endswith(".toml") else scenario
            for combo in combos:
                params = dict(zip(keys, combo))
                for method in self.methods:
                    for seed in self.seeds:
                        runs.append(RunSpec(scenario, method, seed, label, params, dict(self.overrides),
                                            self.duration))
        return runs


def load_sweep_config(path: str | Path, output: str | Path | None = None) -> SweepConfig:
    """Read and validate a sweep config file.

    Args:
        path: The TOML file.
        output: Results folder, overriding the file's ``output``.

    Raises:
        SweepConfigError: a missing file, bad TOML, an unknown key or a bad value
            (naming the key, the value and what is allowed).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepConfigError(str(path), "", str(path), "an existing sweep config (.toml) file") from None
    except tomllib.TOMLDecodeError as error:
        raise SweepConfigError(str(path), "", str(error), "valid TOML") from None
    return parse_sweep_config(data, path, output)


def parse_sweep_config(data: Mapping[str, Any], path: str | Path = "<sweep>", output: str | Path | None = None
                       ) -> SweepConfig:
    """Validate a sweep config given as a dict (what :func:`load_sweep_config` reads)."""
    path = Path(path)
    base = path.parent if path.name != "<sweep>" else Path.cwd()

    def fail(key: str, value: Any, allowed: str) -> SweepConfigError:
        return SweepConfigError(str(path), key, value, allowed)

    for key in data:
        if key not in CONFIG_KEYS:
            raise fail(key, data[key], "one of the keys " + ", ".join(CONFIG_KEYS))
    name = data.get("name", path.stem if path.suffix else "sweep")
    if not isinstance(name, str) or not name.strip():
        raise fail("name", name, "a non-empty string")

    scenarios = data.get("scenarios")
    if scenarios is None:
        raise fail("scenarios", None, "a non-empty list of bundled scenario names or .toml paths (required)")
    if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
        raise fail("scenarios", scenarios, "a non-empty list of bundled scenario names or .toml paths")
    from .scenario import bundled_scenarios

    bundled = bundled_scenarios()
    resolved = []
    for index, scenario in enumerate(scenarios):
        if scenario in bundled:
            resolved.append(scenario)
            continue
        candidate = Path(scenario) if Path(scenario).is_absolute() else base / scenario
        if not candidate.is_file():
            raise fail(f"scenarios[{index}]", scenario, "a bundled scenario (" + ", ".join(bundled)
                       + ") or an existing .toml file (relative to the config)")
        resolved.append(str(candidate.resolve()))

    methods = data.get("methods", list(METHODS))
    if not isinstance(methods, list) or not methods:
        raise fail("methods", methods, "a non-empty list of " + ", ".join(METHODS))
    for index, method in enumerate(methods):
        if method not in METHODS:
            raise fail(f"methods[{index}]", method, ", ".join(METHODS))

    seeds = data.get("seeds", [0])
    if isinstance(seeds, bool):
        raise fail("seeds", seeds, "a count >= 1 or a list of integers >= 0")
    if isinstance(seeds, int):
        if seeds < 1:
            raise fail("seeds", seeds, "a count >= 1 or a list of integers >= 0")
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise fail("seeds", seeds, "a count >= 1 or a non-empty list of integers >= 0")

    duration = data.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                 or not math.isfinite(duration) or duration <= 0):
        raise fail("duration", duration, "a duration > 0 [s]")

    folder = output if output is not None else data.get("output", f"{name}-sweep")
    if not isinstance(folder, (str, Path)) or not str(folder).strip():
        raise fail("output", folder, "a folder path")
    folder = Path(folder)
    if output is None and not folder.is_absolute():
        folder = base / folder

    fmt = data.get("format", "auto")
    if fmt not in FORMATS:
        raise fail("format", fmt, ", ".join(FORMATS))
    if fmt == "auto":
        fmt = "parquet" if _has_pyarrow() else "csv"
    elif fmt == "parquet" and not _has_pyarrow():
        raise fail("format", "parquet", f"'csv', or install pyarrow for 'parquet' ({INSTALL_HINT} and pip install pyarrow)")

    counts = {}
    for key, default in (("workers", 2), ("threads_per_worker", 1)):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise fail(key, value, "an integer >= 1")
        counts[key] = value

    summary = data.get("summary_metrics", list(DEFAULT_SUMMARY))
    if not isinstance(summary, list) or not summary:
        raise fail("summary_metrics", summary, "a non-empty list of " + ", ".join(METRIC_COLUMNS))
    for index, metric in enumerate(summary):
        if metric not in METRIC_COLUMNS:
            raise fail(f"summary_metrics[{index}]", metric, ", ".join(METRIC_COLUMNS))

    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        raise fail("overrides", overrides, "a table of dotted scenario keys")
    vary = data.get("vary", {})
    if not isinstance(vary, dict):
        raise fail("vary", vary, "a table of dotted scenario keys, each a non-empty list of values")
    for key, values in vary.items():
        if not isinstance(values, list) or not values:
            raise fail(f"vary.{key}", values, "a non-empty list of values")

    config = SweepConfig(
        path=path, name=name, scenarios=tuple(resolved), methods=tuple(methods), seeds=tuple(seeds),
        duration=None if duration is None else float(duration), output=folder, format=fmt,
        workers=counts["workers"], threads_per_worker=counts["threads_per_worker"],
        summary_metrics=tuple(summary), overrides=dict(overrides),
        vary={key: tuple(values) for key, values in vary.items()},
    )
    _check_overrides(config, fail)
    return config


def _check_overrides(config: SweepConfig, fail: Any) -> None:
    """Apply the overrides and the first value of every varied key to each scenario
    once, so that a bad key fails now, naming the sweep's key, not in a worker."""
    from .exceptions import ScenarioError

    for scenario in config.scenarios:
        loaded = _load(scenario)
        try:
            loaded.with_overrides(dict(config.overrides))
        except ScenarioError as error:
            raise fail(f"overrides.{error.key}", error.value, error.allowed) from None
        for key, values in config.vary.items():
            for value in values:
                try:
                    loaded.with_overrides({**config.overrides, key: value})
                except ScenarioError as error:
                    raise fail(f"vary.{key}", value, error.allowed) from None


def _load(scenario: str) -> Any:
    from .scenario import bundled_scenario, bundled_scenarios, load_scenario

    return bundled_scenario(scenario) if scenario in bundled_scenarios() else load_scenario(scenario)


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


# -- one run (what a worker does) ---------------------------------------------------------
def run_one(spec: RunSpec) -> dict[str, Any]:
    """Build and run one scenario in memory (no files) and return its row.

    A failure becomes a row with ``status = "error"`` and the error's message, so a
    sweep goes on; its metrics are empty.
    """
    from .build import build
    from .metrics import compute_metrics
    from .runner import range_goal_of

    start = time.perf_counter()
    row: dict[str, Any] = {"run_id": spec.run_id, "scenario": spec.label, "method": spec.method, "seed": spec.seed,
                           "params": json.dumps(dict(spec.params), sort_keys=True)}
    try:
        scenario = _load(spec.scenario)
        changes: dict[str, Any] = {"method": spec.method, "seed": spec.seed}
        if spec.duration is not None:
            changes["duration"] = spec.duration
        scenario = scenario.with_overrides({**spec.overrides, **spec.params}, **changes)
        built = build(scenario, spec.method)
        log = built.simulation.run()
        metrics = compute_metrics(log, scenario.name, spec.method, range_goal_of(scenario))
        row.update(flatten_metrics(metrics))
        row["command_roughness"] = command_roughness(log["command"], scenario.dt)
        row.update(status="ok", error="")
    except Exception as error:  # noqa: BLE001 - a failed run is a row, the sweep goes on
        row.update(status="error", error=f"{type(error).__name__}: {error}"[:500])
    row["wall_time_s"] = time.perf_counter() - start
    return row


def flatten_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics of :func:`vlink.compute_metrics` as flat columns (:data:`METRIC_COLUMNS`)."""
    flat = {key: metrics.get(key) for key in METRIC_COLUMNS if key in metrics}
    timing = metrics.get("step_time_us") or {}
    flat["step_time_us_median"] = timing.get("median")
    flat["step_time_us_p95"] = timing.get("p95")
    return flat


def command_roughness(commands: Any, dt: float) -> float | None:
    r"""RMS over the run of :math:`\|\dot q_{k+1} - \dot q_k\| / dt`: how much the robot's
    command jumps from one step to the next, in [rad/s^2] (or [m/s^2]); 0 for a
    constant command, ``None`` for fewer than two steps."""
    import numpy as np

    commands = np.asarray(commands, dtype=float)
    if commands.ndim != 2 or commands.shape[0] < 2:
        return None
    changes = np.linalg.norm(np.diff(commands, axis=0), axis=1) / dt
    value = float(np.sqrt(np.mean(changes**2)))
    return value if math.isfinite(value) else None


# -- results file ----------------------------------------------------------------------------
class ResultsFile:
    """Rows of a sweep, appended as runs finish; knows which runs are done.

    CSV: one file, one line per run, flushed after each. Parquet: one part file per
    run under ``parts/`` (parquet files cannot be appended to), joined into
    ``results.parquet`` by :meth:`finish`.
    """

    def __init__(self, folder: Path, fmt: str = "csv") -> None:
        self.folder = Path(folder)
        self.format = fmt
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / ("results.csv" if fmt == "csv" else "results.parquet")
        self.parts = self.folder / "parts"

    def rows(self) -> list[dict[str, Any]]:
        """Every row written so far (values as read back: CSV gives strings, parsed here)."""
        if self.format == "csv":
            if not self.path.exists():
                return []
            with self.path.open(newline="") as handle:
                reader = csv.DictReader(handle)
                if reader.fieldnames is not None and tuple(reader.fieldnames) != COLUMNS:
                    raise SweepConfigError(str(self.path), "", list(reader.fieldnames),
                                           "a results.csv of this vlink version (columns " + ", ".join(COLUMNS)
                                           + "); use another output folder")
                return [_parse(row) for row in reader]
        import pyarrow.parquet as pq

        rows = []
        if self.path.exists():
            rows += pq.read_table(self.path).to_pylist()
        if self.parts.exists():
            for part in sorted(self.parts.glob("*.parquet")):
                rows += pq.read_table(part).to_pylist()
        return rows

    def done(self) -> set[str]:
        """run_ids already finished with status ``ok``."""
        return {str(row["run_id"]) for row in self.rows() if row.get("status") == "ok"}

    def append(self, row: Mapping[str, Any]) -> None:
        values = {column: row.get(column) for column in COLUMNS}
        if self.format == "csv":
            new = not self.path.exists() or self.path.stat().st_size == 0
            with self.path.open("a", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=COLUMNS)
                if new:
                    writer.writeheader()
                writer.writerow({key: "" if value is None else value for key, value in values.items()})
                handle.flush()
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.parts.mkdir(exist_ok=True)
        table = pa.Table.from_pylist([values], schema=_arrow_schema())
        part = self.parts / f"{values['run_id']}-{time.time_ns()}.parquet"
        pq.write_table(table, part)

    def finish(self) -> None:
        """Parquet: join the parts into ``results.parquet`` (keeping the last row of
        each run) and remove them. CSV: nothing to do."""
        if self.format == "csv" or not self.parts.exists():
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        latest: dict[str, dict[str, Any]] = {}
        for row in self.rows():
            if row["run_id"] not in latest or latest[row["run_id"]].get("status") != "ok":
                latest[row["run_id"]] = row
        temporary = self.path.with_suffix(".parquet.tmp")
        pq.write_table(pa.Table.from_pylist(list(latest.values()), schema=_arrow_schema()), temporary)
        temporary.replace(self.path)
        for part in self.parts.glob("*.parquet"):
            part.unlink()
        self.parts.rmdir()


def _arrow_schema() -> Any:
    import pyarrow as pa

    types = {"run_id": pa.string(), "scenario": pa.string(), "method": pa.string(), "seed": pa.int64(),
             "params": pa.string(), "status": pa.string(), "error": pa.string(), "steps": pa.int64(),
             "occluded_steps": pa.int64(), "collisions": pa.int64()}
    return pa.schema([(column, types.get(column, pa.float64())) for column in COLUMNS])


def _parse(row: Mapping[str, str]) -> dict[str, Any]:
    parsed: dict[str, Any] = {}
    for key, value in row.items():
        if key in ("run_id", "scenario", "method", "params", "status", "error"):
            parsed[key] = value
        elif value == "" or value is None:
            parsed[key] = None
        else:
            try:
                number = float(value)
            except ValueError:
                parsed[key] = value
                continue
            parsed[key] = int(number) if key in ("seed", "steps", "occluded_steps", "collisions") else number
    return parsed


# -- the engine --------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        results: The results file.
        rows: Every row in it at the end (earlier runs included).
        ran: How many runs this call ran.
        skipped: How many were already done.
        failed: How many of this call's runs ended with status ``error``.
        summary: The summary table (markdown).
        files: The summary and plot files written.
    """

    results: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    summary: str
    files: list[Path]


def dask_distributed() -> Any:
    """``dask.distributed``, or :class:`BenchDependencyMissing` naming the extra."""
    try:
        import dask.distributed as distributed
    except ImportError:
        raise BenchDependencyMissing("dask.distributed") from None
    return distributed


def run_specs(
    specs: Sequence[RunSpec],
    results: ResultsFile,
    scheduler: str | None = None,
    workers: int = 2,
    threads_per_worker: int = 1,
    processes: bool = True,
    progress: bool = True,
    client: Any = None,
) -> tuple[int, int, int]:
    """Run the specs not yet done on Dask, appending each row as it finishes.

    Args:
        specs: The runs.
        results: Where rows go (and which runs are done).
        scheduler: Address of an existing scheduler (``tcp://host:8786``); ``None``
            starts a LocalCluster of ``workers`` workers for the call.
        workers: LocalCluster workers.
        threads_per_worker: LocalCluster threads per worker (1: the runs are CPU bound
            and hold the GIL).
        processes: LocalCluster workers as processes (``False``: threads of this
            process, e.g. in tests).
        progress: Show a tqdm progress bar on stderr.
        client: An existing ``dask.distributed.Client`` to use instead.

    Returns:
        (ran, skipped, failed) counts.
    """
    distributed = dask_distributed()
    done = results.done()
    todo = [spec for spec in specs if spec.run_id not in done]
    # The same run twice in one grid (e.g. a duplicated seed) runs once.
    unique = list({spec.run_id: spec for spec in todo}.values())
    skipped = len(specs) - len(todo)
    if not unique:
        return 0, skipped, 0
    cluster = None
    own_client = client is None
    if own_client:
        if scheduler is None:
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=threads_per_worker,
                                               processes=processes, dashboard_address=":0")  # any free port: never clash with another cluster
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler)
    bar = None
    failed = 0
    try:
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(unique), unit="run", desc="vlink sweep")
        futures = client.map(run_one, unique, pure=False)
        for future in distributed.as_completed(futures):
            row = future.result()
            results.append(row)
            failed += row.get("status") != "ok"
            if bar is not None:
                bar.update(1)
            future.release()
    finally:
        if bar is not None:
            bar.close()
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
    results.finish()
    return len(unique), skipped, failed


def run_sweep(
    config: SweepConfig | str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: bool = True,
    client: Any = None,
    plots: bool = True,
) -> SweepResult:
    """Run a sweep (see the module docstring); resumable.

    Args:
        config: A :class:`SweepConfig` or the path of its TOML file.
        scheduler: Address of an existing Dask scheduler; default a LocalCluster.
        workers: LocalCluster workers (default the config's ``workers``).
        processes: LocalCluster workers as processes (default) or threads.
        progress: Show a progress bar.
        client: An existing ``dask.distributed.Client``.
        plots: Write the box plots.

    Raises:
        SweepConfigError: a bad config.
        BenchDependencyMissing: dask.distributed is not installed.
    """
    if not isinstance(config, SweepConfig):
        config = load_sweep_config(config)
    dask_distributed()  # fail before any work when dask is missing
    results = ResultsFile(config.output, config.format)
    specs = config.runs()
    ran, skipped, failed = run_specs(
        specs, results, scheduler=scheduler, workers=workers or config.workers,
        threads_per_worker=config.threads_per_worker, processes=processes, progress=progress, client=client,
    )
    rows = results.rows()
    summary = summarize(rows, config.summary_metrics)
    files = [config.output / "summary.md"]
    files[0].write_text(f"# Sweep {config.name}\n\n{summary}\n")
    if plots:
        files += plot_summary(rows, config.summary_metrics, config.output)
    return SweepResult(results.path, rows, ran, skipped, failed, summary, files)


# -- summary -----------------------------------------------------------------------------------
def _groups(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str, str], list[Mapping[str, Any]]]:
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
    for (scenario, params, method), group in sorted(_groups(rows).items()):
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

    groups = sorted(_groups([row for row in rows if row.get("status") == "ok"]).items())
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


__all__ = [
    "BenchDependencyMissing",
    "COLUMNS",
    "ResultsFile",
    "RunSpec",
    "SweepConfig",
    "SweepConfigError",
    "SweepResult",
    "command_roughness",
    "dask_distributed",
    "flatten_metrics",
    "load_sweep_config",
    "parse_sweep_config",
    "plot_summary",
    "run_one",
    "run_specs",
    "run_sweep",
    "summarize",
]
