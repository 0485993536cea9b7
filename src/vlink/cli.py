r"""The ``vlink`` command: ``vlink demo``, ``vlink run FILE``, ``vlink scenarios``, ``vlink bench sweep CONFIG``.

Errors that come from what the user gave (a bad scenario key, an existing run
folder, an unknown robot) are printed as one line naming the value and what is
allowed, with exit status 2; Ctrl-C stops a run cleanly (its log so far is written)
with exit status 130.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vlink.version import __version__
from vlink.vocabulary import ENGINES, METHODS
from vlink.exceptions import NameNotFound, VlinkError

DEMO_SCENARIOS = ("samm-tracking", "samm-visibility")

# The metrics the demo prints side by side, with their units.
DEMO_ROWS = (
    ("visible_fraction", ""),
    ("occluded_steps", "steps"),
    ("min_los_clearance", "m"),
    ("min_robot_clearance", "m"),
    ("collisions", "steps"),
    ("final_range", "m"),
    ("final_bearing", "rad"),
    ("range_rms_error", "m"),
    ("bearing_rms", "rad"),
    ("max_closure_error", "m"),
    ("max_joint_limit_violation", "rad|m"),
)
# What the runs through MuJoCo add: what the rendered images and the servos tell.
MUJOCO_ROWS = (
    ("image_visible_fraction", ""),
    ("partial_steps", "steps"),
    ("visible_fraction", ""),
    ("occluded_steps", "steps"),
    ("min_los_clearance", "m"),
    ("final_range", "m"),
    ("render_time_ms", "ms"),
    ("physics_time_ms", "ms"),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vlink`` command; returns the exit status."""
    previous = {signum: signal.getsignal(signum) for signum in _STOP_SIGNALS}
    # Until the modules a command needs are imported, Ctrl-C and SIGTERM are only noted:
    # raising inside a compiled module's initialisation (NumPy, nanobind's ProxSuite)
    # aborts the interpreter or leaves a half-imported module. Checked once imported.
    for signum in _STOP_SIGNALS:
        signal.signal(signum, _note)
    try:
        parser = _parser()
        args = parser.parse_args(argv)
        if not hasattr(args, "handler"):
            parser.print_help()
            return 2
        _import_for(args)
        for signum in _STOP_SIGNALS:  # from now on a signal stops the run like Ctrl-C does
            signal.signal(signum, _interrupt)
        if _INTERRUPTED:
            raise KeyboardInterrupt
        return int(args.handler(args) or 0)
    except VlinkError as error:
        print(f"vlink: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vlink: interrupted", file=sys.stderr)
        return 130
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Set when Ctrl-C or SIGTERM arrived while the command's modules were being imported.
_INTERRUPTED = False


def _note(signum: int, frame: Any) -> None:
    global _INTERRUPTED
    _INTERRUPTED = True


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _import_for(args: argparse.Namespace) -> None:
    """Import what the command will use (Pinocchio, Coal, ProxSuite, ...), signals noted only."""
    if args.handler in (_run, _demo):
        import vlink.app.runner  # noqa: F401 - the scenario, build, controller and solver modules with it
        import vlink.scenario.build  # noqa: F401


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vlink",
        description="Visual servoing by redundancy control: virtual links, null-space laws and hierarchical QP.",
    )
    parser.add_argument("--version", action="version", version=f"vlink {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")

    demo = commands.add_parser(
        "demo",
        help="reproduce the paper's Fig. 2: Samm tracking a target past a pillar, without and with visibility",
        description="Run samm-tracking and samm-visibility, print their key metrics side by side, and write "
        "the plots (Fig. 2 among them) and one MeshCat animation.html per scenario; then run the same pair "
        "through MuJoCo (physics and a rendered camera) and write a contact sheet of both cameras' images at "
        "the same instants and each camera's view as camera.gif.",
    )
    demo.add_argument("--method", choices=METHODS, help="solve both scenarios with this method (default: the files')")
    demo.add_argument("--out", type=Path, help="output folder (default: ./vlink-demo, or the next free vlink-demo-N)")
    demo.add_argument("--force", action="store_true", help="write into --out even if it holds an earlier run")
    demo.add_argument("--duration", type=float, help="shorten the runs to this many seconds")
    demo.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    demo.add_argument("--no-mujoco", action="store_true", help="skip the runs through MuJoCo's physics and rendered camera")
    demo.set_defaults(handler=_demo)

    run = commands.add_parser(
        "run",
        help="run a scenario file (or a bundled scenario's name)",
        description="Run one scenario and write metrics.json, log.npz, plots and animation.html to its folder.",
    )
    run.add_argument("file", help="a scenario .toml file, or the name of a bundled scenario (see `vlink scenarios`)")
    run.add_argument("--method", choices=METHODS, help="override the scenario's solver.method")
    run.add_argument("--out", type=Path, help="run folder (default: the scenario's output.folder, or the next free one)")
    run.add_argument("--json", action="store_true", help="also print metrics.json to stdout")
    run.add_argument("--force", action="store_true", help="write into --out even if it holds an earlier run")
    run.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    run.add_argument("--engine", choices=ENGINES, help="override the scenario's simulator.engine: kinematic, or "
                     "mujoco (physics and a rendered camera)")
    run.add_argument("--viz", action="store_true", help="show the run live in MeshCat (a server on 127.0.0.1)")
    run.add_argument("--zmq-url", help="with --viz: connect to this running MeshCat server instead of starting one")
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    run.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    run.set_defaults(handler=_run)

    scenarios = commands.add_parser("scenarios", help="list the bundled scenarios", description="List the bundled scenarios.")
    scenarios.set_defaults(handler=_scenarios)

    bench = commands.add_parser(
        "bench", help="benchmarks: sweeps of scenarios x methods x seeds on Dask",
        description="Benchmark tools. They need the bench extra: pip install \"vlink[bench]\".",
    )
    bench_commands = bench.add_subparsers(title="bench commands", metavar="BENCH_COMMAND")
    sweep = bench_commands.add_parser(
        "sweep",
        help="run a grid of scenarios x methods x seeds on Dask (resumable)",
        description="Run every run of a sweep config (TOML; its keys are listed in vlink.bench's docstring and "
        "benchmarks/README.md) on a Dask LocalCluster, or on an existing scheduler; one row per run is appended "
        "to OUTPUT/results.csv (or .parquet with pyarrow) as runs finish, runs already done are skipped, and a "
        "summary table and box plots are written at the end.",
    )
    sweep.add_argument("config", type=Path, help="the sweep config (.toml)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="use the Dask scheduler at ADDRESS (tcp://host:8786) "
                       "instead of starting a LocalCluster")
    sweep.add_argument("--workers", type=int, help="LocalCluster workers (default: the config's workers, 2)")
    sweep.add_argument("--out", type=Path, help="results folder (default: the config's output)")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--no-plots", action="store_true", help="no box plots")
    sweep.set_defaults(handler=_bench_sweep)
    bench.set_defaults(handler=lambda args: _usage(bench))
    return parser


def _usage(parser: argparse.ArgumentParser) -> int:
    """A command group without its command: its help, and the exit status of a usage error."""
    parser.print_help()
    return 2


def _bench_sweep(args: argparse.Namespace) -> int:
    from vlink.exceptions import InvalidInput
    from vlink.bench.config import load_sweep_config
    from vlink.bench.engine import run_sweep

    if args.workers is not None and args.workers < 1:
        raise InvalidInput("--workers", args.workers, "an integer >= 1")
    config = load_sweep_config(args.config, output=args.out)
    result = run_sweep(config, scheduler=args.scheduler, workers=args.workers,
                       progress=not args.no_progress, plots=not args.no_plots)
    print(result.summary)
    print(f"vlink: sweep {config.name}: {result.ran} runs ({result.failed} failed), {result.skipped} already done; "
          f"rows in {result.results}", file=sys.stderr)
    return 1 if result.failed else 0


def _load(file: str):
    from vlink.scenario.load import bundled_scenarios, load_scenario

    path = Path(file)
    bundled = bundled_scenarios()
    if not path.exists() and file in bundled:
        path = bundled[file]
    elif not path.exists() and path.suffix != ".toml" and "/" not in file:
        # Neither a file nor a bundled name: most likely a mistyped bundled name.
        raise NameNotFound("scenario", file, bundled, hint="or give the path of a scenario .toml file")
    return load_scenario(path)


def _scenarios(args: argparse.Namespace) -> int:
    from vlink.scenario.load import bundled_scenarios, load_scenario

    scenarios = bundled_scenarios()
    width = max(len(name) for name in scenarios)
    for name, path in scenarios.items():
        scenario = load_scenario(path)
        print(f"{name:<{width}}  {scenario.solver.method:<8}  {scenario.description}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from vlink.app.runner import metrics_json, run_scenario
    from vlink.app.verdict import run_verdict

    scenario = _load(args.file)
    if args.duration is not None:
        scenario = scenario.with_overrides(duration=args.duration)
    if args.engine is not None:
        scenario = scenario.with_overrides(engine=args.engine)
    from vlink.scenario.build import build

    built = build(scenario, args.method)
    viewer = None
    if args.viz:
        from vlink.viz.live import LiveViewer

        viewer = LiveViewer(
            built.chain,
            built.world if len(built.world) else None,
            zmq_url=args.zmq_url,
            appear_times=built.scenario.appear_times() if len(built.world) else None,
        )
    try:
        result = run_scenario(
            built.scenario,
            out=args.out,
            force=args.force,
            plots=False if args.no_plots else None,
            animation=False if args.no_animation else None,
            progress=sys.stderr.isatty() and built.scenario.steps * built.scenario.dt > 3.0,
            on_step=viewer.on_step if viewer is not None else None,
            built=built,
        )
    finally:
        if viewer is not None:
            viewer.close()
    if args.json:
        print(metrics_json(result.metrics))
    state = "interrupted after" if result.interrupted else "finished:"
    print(f"vlink: {scenario.name} ({result.metrics['method']}) {state} {result.metrics['steps']} steps; "
          f"outputs in {result.folder}", file=sys.stderr)
    print(f"vlink: verdict: {run_verdict(result.metrics, result.log, _first_blockers(result))}", file=sys.stderr)
    return 130 if result.interrupted else 0


def _first_blockers(result: Any) -> list[str]:
    """What blocked the first link's line of sight at the first step (to say why a target was never seen)."""
    import numpy as np

    truth, log = result.built.simulation.truth, result.log
    if truth is None or not len(log.get("t", ())):
        return []
    q_true = np.concatenate([np.asarray(log["q_robot"][0], dtype=float), np.asarray(log["s_true"][0], dtype=float)])
    truth.place(q_true, float(log["t"][0]))
    return list(truth.blockers(0)) if truth.is_occluded(0) else []


def _demo(args: argparse.Namespace) -> int:
    from vlink.outputs import claim_free_folder, prepare_run_folder
    from vlink.app.plots import plot_fig2
    from vlink.app.runner import run_scenario
    from vlink.scenario.load import bundled_scenario

    root = prepare_run_folder(args.out, force=args.force) if args.out else claim_free_folder("vlink-demo")
    results = []
    for name in DEMO_SCENARIOS:
        scenario = bundled_scenario(name)
        if args.duration is not None:
            scenario = scenario.with_overrides(duration=args.duration)
        print(f"vlink demo: running {name} ...", file=sys.stderr)
        results.append(
            run_scenario(
                scenario,
                method=args.method,
                out=root / name,
                force=args.force,
                animation=False if args.no_animation else True,
                progress=sys.stderr.isatty(),
            )
        )
        if results[-1].interrupted:
            print(f"vlink demo: interrupted; the log so far is in {results[-1].folder}", file=sys.stderr)
            return 130
    fig2 = plot_fig2(
        results[0].log, results[1].log, results[0].built.scenario, results[1].built.scenario, root / "fig2.png",
        titles=("target tracking only", "target tracking keeping visibility"),
    )
    print(_table(results))
    print(f"\nFig. 2: {fig2}")
    for result in results:
        extra = "  (animation.html)" if "animation.html" in result.files else ""
        print(f"{result.built.scenario.name}: {result.folder}{extra}")
    if args.no_mujoco:
        return 0
    return _demo_mujoco(args, root)


def _demo_mujoco(args: argparse.Namespace, root: Path) -> int:
    """Fig. 2 closed through MuJoCo: servoed robot, rendered camera, detector on the pixels."""
    from vlink.app.camera_views import write_contact_sheet
    from vlink.app.runner import run_scenario
    from vlink.scenario.load import bundled_scenario

    results = []
    for name in DEMO_SCENARIOS:
        scenario = bundled_scenario(name).with_overrides(engine="mujoco", name=f"{name}-mujoco")
        if args.duration is not None:
            scenario = scenario.with_overrides(duration=args.duration)
        print(f"vlink demo: running {name} through MuJoCo ...", file=sys.stderr)
        results.append(run_scenario(scenario, method=args.method, out=root / f"{name}-mujoco", force=args.force,
                                    plots=False, animation=False, progress=sys.stderr.isatty()))
        if results[-1].interrupted:
            print(f"vlink demo: interrupted; the log so far is in {results[-1].folder}", file=sys.stderr)
            return 130
    rows = [("tracking only", results[0].frames.snapshots if results[0].frames else {}),
            ("keeping visibility", results[1].frames.snapshots if results[1].frames else {})]
    sheet = None
    if all(snapshots for _, snapshots in rows):
        sheet = write_contact_sheet(root / "fig2_camera.png", rows,
                                    title="Fig. 2 through MuJoCo: what each run's camera saw")
    print("\nThrough MuJoCo (physics, rendered camera, colour-blob detector):")
    print(_table(results, MUJOCO_ROWS))
    if sheet is not None:
        print(f"\ncamera images at the same instants: {sheet}")
    for result in results:
        print(f"{result.built.scenario.name}: {result.folder}  (camera.gif)")
    return 0


def _table(results: list[Any], keys: Sequence[tuple[str, str]] = ()) -> str:
    """The demo's metrics side by side, one column per run."""
    headers = [f"{r.built.scenario.name} ({r.metrics['method']})" for r in results]
    rows = [("metric", *headers)]
    for key, unit in keys or DEMO_ROWS:
        label = f"{key} [{unit}]" if unit else key
        rows.append((label, *(_format(r.metrics.get(key)) for r in results)))
    timing = [r.metrics.get("step_time_us") or {} for r in results]
    rows.append(("step time median [us]", *(_format(t.get("median")) for t in timing)))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)) for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def _format(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
