r"""Sweep configs: a TOML grid of scenarios x methods x seeds (x varied keys), validated with errors that name the key."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vlink.vocabulary import METHODS
from vlink.exceptions import VlinkError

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
    from vlink.scenario.load import bundled_scenarios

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
        fmt = "parquet" if has_pyarrow() else "csv"
    elif fmt == "parquet" and not has_pyarrow():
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
    check_overrides(config, fail)
    return config


def check_overrides(config: SweepConfig, fail: Any) -> None:
    """Apply the overrides and the first value of every varied key to each scenario
    once, so that a bad key fails now, naming the sweep's key, not in a worker."""
    from vlink.exceptions import ScenarioError

    for scenario in config.scenarios:
        loaded = load_sweep_scenario(scenario)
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


def load_sweep_scenario(scenario: str) -> Any:
    from vlink.scenario.load import bundled_scenario, bundled_scenarios, load_scenario

    return bundled_scenario(scenario) if scenario in bundled_scenarios() else load_scenario(scenario)


def has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


