"""The benchmark scripts in their short modes, and the Dask sweep engine (issue 8).

Nothing here asserts a speed: the scripts report times, the tests check that they
run, write their tables and plots, and that the sweep resumes and refuses bad configs.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from vlink.bench.config import COLUMNS, SweepConfigError, load_sweep_config, parse_sweep_config
from vlink.bench.results import ResultsFile
from vlink.bench.run import command_roughness
from vlink.bench.engine import run_sweep

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"


def _script(name: str, tmp_path: Path, *extra: str) -> str:
    result = subprocess.run(
        [sys.executable, str(BENCHMARKS / name), "--short", "--out", str(tmp_path), *extra],
        capture_output=True, text=True, timeout=240, cwd=tmp_path,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result.stdout


def _section(readme: Path, title: str) -> str:
    text = readme.read_text()
    assert title in text
    return text.split(title, 1)[1]


def test_step_cost_short(tmp_path: Path) -> None:
    _script("step_cost.py", tmp_path)
    section = _section(tmp_path / "README.md", "## Per-step cost of the three laws")
    for robot in ("planar3", "samm", "tiago (large)"):
        for method in ("paper", "priority", "hqp"):
            assert f"| {robot} | {method} |" in section
    assert "nan" not in section.lower()
    for name in ("obstacles", "links", "levels", "breakdown"):
        png = tmp_path / f"step_cost_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "step_cost.json").exists()


def test_hqp_backends_short(tmp_path: Path) -> None:
    _script("hqp_backends.py", tmp_path)
    section = _section(tmp_path / "README.md", "## hqp backends: the ProxSuite cascade and DAQP's hierarchy")
    for backend in ("proxsuite", "daqp"):
        assert f"| {backend} |" in section
    assert "fallbacks to the cascade" in section and "nan" not in section.lower()
    assert (tmp_path / "hqp_backends.json").exists()


def test_peers_short(tmp_path: Path) -> None:
    _script("peers.py", tmp_path)
    section = _section(tmp_path / "README.md", "## vlink against its peers: Pink and mink")
    for loop in ("vlink paper", "vlink priority", "vlink hqp (proxsuite)", "vlink hqp (daqp)", "Pink", "mink"):
        assert f"| {loop} |" in section
    for part in ("### ur5 on the omni base", "### panda on the omni base", "16 and 1024 obstacles", "### Targets"):
        assert part in section
    assert "nan" not in section.lower()
    assert (tmp_path / "peers.json").exists()


def test_scripts_rewrite_only_their_own_section(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\n## Distance queries against the number of obstacles\n\nkept table\n")
    _script("vs_pink.py", tmp_path)
    _script("vs_pink.py", tmp_path)  # twice: the section is replaced, not appended again
    text = readme.read_text()
    assert "kept table" in text
    assert text.count("## vlink against Pink") == 1
    section = _section(readme, "## vlink against Pink")
    for loop in ("vlink paper", "vlink priority", "vlink hqp", "Pink"):
        assert f"| {loop} |" in section
    assert "ratio to Pink" in section


def test_quality_short(tmp_path: Path) -> None:
    _script("quality.py", tmp_path)
    section = _section(tmp_path / "README.md", "## Quality on random obstacle fields")
    for method in ("paper", "priority", "hqp"):
        assert f"| {method} | 2 | 0 |" in section
    assert (tmp_path / "quality_boxplots.png").read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader((tmp_path / "quality" / "results.csv").open()))
    assert len(rows) == 6 and {row["status"] for row in rows} == {"ok"}


# -- the sweep engine --------------------------------------------------------------------


def _tiny(tmp_path: Path, **extra: str) -> Path:
    lines = [
        'name = "tiny"',
        'scenarios = ["planar-visibility"]',
        'methods = ["paper", "hqp"]',
        "seeds = 2",
        "duration = 0.2",
        'output = "out"',
        'format = "csv"',
        "[vary]",
        '"obstacles[0].position" = [[1.8, 0.0, 0.0], [1.8, 0.1, 0.0]]',
    ]
    for key, value in extra.items():
        lines.insert(1, f"{key} = {value}")
    path = tmp_path / "tiny.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_sweep_runs_the_grid_then_resumes(tmp_path: Path, client) -> None:
    config = load_sweep_config(_tiny(tmp_path))
    assert len(config.runs()) == 2 * 2 * 2  # methods x seeds x varied positions
    first = run_sweep(config, client=client, progress=False)
    assert (first.ran, first.skipped, first.failed) == (8, 0, 0)
    results = tmp_path / "out" / "results.csv"
    rows = list(csv.DictReader(results.open()))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 8
    assert {row["status"] for row in rows} == {"ok"}
    assert {row["method"] for row in rows} == {"paper", "hqp"}
    assert all(float(row["steps"]) == 20 for row in rows)
    assert (tmp_path / "out" / "summary.md").exists() and (tmp_path / "out" / "visible_fraction.png").exists()
    assert "| planar-visibility |" in first.summary

    second = run_sweep(config, client=client, progress=False)
    assert (second.ran, second.skipped) == (0, 8)
    assert len(list(csv.DictReader(results.open()))) == 8  # nothing appended

    # One more seed: only its runs are new.
    bigger = parse_sweep_config({**_raw(tmp_path / "tiny.toml"), "seeds": 3}, tmp_path / "tiny.toml")
    third = run_sweep(bigger, client=client, progress=False, plots=False)
    assert (third.ran, third.skipped) == (4, 8)
    assert len(ResultsFile(tmp_path / "out").rows()) == 12


def test_sweep_retries_failed_runs(tmp_path: Path, client) -> None:
    results = ResultsFile(tmp_path / "out")
    config = load_sweep_config(_tiny(tmp_path))
    spec = config.runs()[0]
    results.append({"run_id": spec.run_id, "scenario": "planar-visibility", "method": spec.method,
                    "seed": spec.seed, "params": "{}", "status": "error", "error": "killed"})
    run = run_sweep(config, client=client, progress=False, plots=False)
    assert (run.ran, run.skipped) == (8, 0)  # the failed run is tried again


def _raw(path: Path) -> dict:
    import tomllib

    return tomllib.loads(path.read_text())


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('scenarios = ["planar-visibility"]\nbogus = 1', "bogus"),
        ('methods = ["paper"]', "scenarios"),
        ('scenarios = ["no-such-scenario"]', "scenarios[0]"),
        ('scenarios = ["planar-visibility"]\nmethods = ["qp"]', "methods[0]"),
        ('scenarios = ["planar-visibility"]\nseeds = 0', "seeds"),
        ('scenarios = ["planar-visibility"]\nseeds = [1, -2]', "seeds"),
        ('scenarios = ["planar-visibility"]\nduration = -1.0', "duration"),
        ('scenarios = ["planar-visibility"]\nformat = "xlsx"', "format"),
        ('scenarios = ["planar-visibility"]\nworkers = 0', "workers"),
        ('scenarios = ["planar-visibility"]\nsummary_metrics = ["speed"]', "summary_metrics[0]"),
        ('scenarios = ["planar-visibility"]\n[overrides]\n"robot.wings" = 2', "overrides.robot.wings"),
        ('scenarios = ["planar-visibility"]\n[vary]\n"dt" = [0.01, -1.0]', "vary.dt"),
        ('scenarios = ["planar-visibility"]\n[vary]\n"dt" = 0.01', "vary.dt"),
        ("scenarios = [", ""),
    ],
)
def test_bad_sweep_configs_name_the_key(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(SweepConfigError) as caught:
        load_sweep_config(path)
    assert caught.value.key == key
    if key:
        assert repr(key) in str(caught.value) or key in str(caught.value)
    assert str(path) in str(caught.value)


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(SweepConfigError, match="existing sweep config"):
        load_sweep_config(tmp_path / "nope.toml")


def test_cli_bench_sweep(tmp_path: Path) -> None:
    from vlink.cli import main

    path = _tiny(tmp_path, workers="1")
    assert main(["bench", "sweep", str(path), "--no-progress", "--no-plots", "--out", str(tmp_path / "cli")]) == 0
    assert len(list(csv.DictReader((tmp_path / "cli" / "results.csv").open()))) == 8
    bad = tmp_path / "bad.toml"
    bad.write_text('scenarios = ["planar-visibility"]\nwokers = 2\n')
    assert main(["bench", "sweep", str(bad)]) == 2


def test_bench_sweep_help_needs_no_dask() -> None:
    # --help must work where dask is not installed: block its import in a child process.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'dask' or name.startswith('dask.') or name == 'distributed':\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from vlink.cli import main\n"
        "try:\n"
        "    main(['bench', 'sweep', '--help'])\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0\n"
        "from vlink.bench import dask_distributed, BenchDependencyMissing\n"
        "try:\n"
        "    dask_distributed()\n"
        "except BenchDependencyMissing as e:\n"
        "    print('MISSING', e)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "--scheduler ADDRESS" in result.stdout
    assert 'pip install "vlink[bench]"' in result.stdout


def test_command_roughness() -> None:
    import numpy as np

    assert command_roughness(np.ones((5, 3)), 0.01) == 0.0
    ramp = np.outer(np.arange(4), [1.0, 0.0])  # the command grows by 1 per step
    assert command_roughness(ramp, 0.5) == pytest.approx(2.0)
    assert command_roughness(np.zeros((1, 3)), 0.01) is None


def test_package_never_imports_bench_dependencies() -> None:
    code = "import sys, vlink, vlink.cli, vlink.bench; print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', 'pink')))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
    # Only vlink.interop (Pink's and mink's own task and limit classes, imported when a user
    # asks for them: the 'interop' extra) may import Pink; nothing else of the package does.
    package = ROOT / "src" / "vlink"
    sources = [path for path in package.rglob("*.py") if path.relative_to(package).parts[0] != "interop"]
    assert sources and not any("import pink" in path.read_text() or "from pink" in path.read_text()
                               for path in sources)
