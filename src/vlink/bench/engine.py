r"""Running a sweep on Dask (a local cluster or a scheduler by address), resumable, with progress."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vlink.bench.config import (
    BenchDependencyMissing,
    RunSpec,
    SweepConfig,
    load_sweep_config,
)
from vlink.bench.results import ResultsFile
from vlink.bench.run import run_one
from vlink.bench.summary import plot_summary, summarize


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


