"""Soak: long closed-loop runs with noise and dropouts (issue 10, item 5).

    python scripts/soak.py                 # planar3 200,000 steps, samm 20,000 steps
    python scripts/soak.py --scale 0.05    # the same, 5 % as long
    python scripts/soak.py --json out.json

Each run circles the target around the scene (so it never leaves for good), with
Gaussian noise, random dropouts and bursts. Checked against the first tenth of the
run, the last tenth must show

- no drift of the closure error (its p95 within DRIFT_FACTOR, plus DRIFT_TOL),
- no growth of memory (RSS and tracemalloc's traced Python memory within
  MEMORY_GROWTH bytes; the loop's log is emptied after every chunk, so what it keeps
  per step does not count),
- no growth of the time per step (median within TIME_FACTOR),
- finite commands within the velocity limits throughout.

Exit status 0 when every check passes, 1 otherwise; the numbers go to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc
from dataclasses import dataclass

import numpy as np

from vlink.scenario.build import build
from vlink.scenario import bundled_scenarios, loads_scenario
from vlink.sim import SimulationLog

DRIFT_FACTOR = 1.5
DRIFT_TOL = 1e-3  # [m]
MEMORY_GROWTH = 8 * 2**20  # [bytes]
TIME_FACTOR = 1.5
# Checks that measure time: the script applies them, the test of a short soak does not
# (a loaded machine slows steps down without anything being wrong).
TIMING_CHECKS = ("no_step_time_growth",)
CHUNKS = 20  # the run is cut in 20 chunks; a tenth is 2 of them


@dataclass(frozen=True)
class Soak:
    """One soak run: a bundled scenario, its circling target, noise and faults."""

    scenario: str
    steps: int
    method: str
    target: str  # the [target] lines replacing the file's trajectory
    noise: str
    faults: str


SOAKS = (
    Soak("planar-tracking", 200_000, "hqp",
         'trajectory = "circle"\ncenter = [1.9, 0.0]\nradius = 0.4\nangular_velocity = 0.3\n',
         "noise = [0.002, 0.002]", "dropout_probability = 0.05\nburst_probability = 0.002\nburst_length = 20\n"),
    Soak("samm-tracking", 20_000, "hqp",
         'trajectory = "circle"\ncenter = [2.4, 0.0, 1.0]\nradius = 0.5\nangular_velocity = 0.2\n'
         'axis = [1.0, 0.0, 0.0]\n',
         "noise = [0.002, 0.001, 0.001]",
         "dropout_probability = 0.05\nburst_probability = 0.002\nburst_length = 20\n"),
)


def scenario_text(soak: Soak, steps: int) -> str:
    """The bundled scenario with the soak's target, noise, faults and length."""
    lines, out, section = bundled_scenarios()[soak.scenario].read_text().splitlines(), [], ""
    dt = None
    for line in lines:
        stripped = line.split("#")[0].strip()
        if stripped.startswith("["):
            section = stripped
        if section == "" and stripped.startswith("dt ="):
            dt = float(stripped.split("=")[1])
        if section == "" and stripped.startswith("duration ="):
            continue
        if section == "[target]" and stripped.split("=")[0].strip() in ("trajectory", "start", "velocity"):
            continue
        if section == "[sensor]" and stripped.startswith("noise ="):
            line = soak.noise
        out.append(line)
        if stripped == "[target]":
            out.append(soak.target)
        if stripped == "[sensor]":
            out += [f"faults.{entry}" for entry in soak.faults.strip().splitlines()]
    assert dt is not None
    out.insert(0, f"duration = {steps * dt!r}")
    return "\n".join(out) + "\n"


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux /proc)."""
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def run_soak(soak: Soak, steps: int | None = None, trace: bool = True) -> dict:
    """Run one soak for ``steps`` (default the soak's) and return its numbers and checks."""
    steps = steps or soak.steps
    scenario = loads_scenario(scenario_text(soak, steps), source=f"<soak {soak.scenario}>")
    built = build(scenario, soak.method)
    simulation = built.simulation
    limit = built.controller.velocity_limit
    chunk = max(steps // CHUNKS, 1)
    if trace:
        tracemalloc.start()
    chunks, finite, within, statuses = [], True, True, {}
    start = time.perf_counter()
    for first in range(0, steps, chunk):
        for k in range(first, min(first + chunk, steps)):
            simulation.step(k)
        log = simulation.log.arrays()
        simulation.log = SimulationLog()  # keep memory bounded: only this chunk's summary stays
        finite &= bool(np.all(np.isfinite(log["command"])) and np.all(np.isfinite(log["phi_dot"])))
        within &= bool(np.all(np.abs(log["command"]) <= limit))
        for name, count in zip(*np.unique(log["status"], return_counts=True)):
            statuses[str(name)] = statuses.get(str(name), 0) + int(count)
        measured = log["measured"][:, 0]
        closure = log["closure_error"][measured] if measured.any() else np.zeros(1)
        chunks.append({
            "closure_p95": float(np.percentile(closure, 95)),
            "closure_max": float(closure.max()),
            "step_time_median": float(np.median(log["step_time"])),
            "rss": rss_bytes(),
            "traced": tracemalloc.get_traced_memory()[0] if trace else 0,
            "measured_fraction": float(measured.mean()),
            "dropped": int(np.count_nonzero(log["fault"] != "")),
        })
    wall = time.perf_counter() - start
    if trace:
        tracemalloc.stop()
    tenth = max(len(chunks) // 10, 1)
    head, tail = chunks[:tenth], chunks[-tenth:]

    def worst(rows, key, reduce=max):
        return reduce(row[key] for row in rows)

    numbers = {
        "closure_p95_first": worst(head, "closure_p95"), "closure_p95_last": worst(tail, "closure_p95"),
        "closure_max": worst(chunks, "closure_max"),
        "step_time_us_first": 1e6 * float(np.median([r["step_time_median"] for r in head])),
        "step_time_us_last": 1e6 * float(np.median([r["step_time_median"] for r in tail])),
        # Memory after the first tenth (warm caches) against the end of the run.
        "rss_mb_first": head[-1]["rss"] / 2**20, "rss_mb_last": tail[-1]["rss"] / 2**20,
        "traced_mb_first": head[-1]["traced"] / 2**20, "traced_mb_last": tail[-1]["traced"] / 2**20,
        "measured_fraction": float(np.mean([r["measured_fraction"] for r in chunks])),
        "faulty_steps": int(sum(r["dropped"] for r in chunks)),
    }
    checks = {
        "finite": finite,
        "within_velocity_limits": within,
        "no_closure_drift": numbers["closure_p95_last"] <= DRIFT_FACTOR * numbers["closure_p95_first"] + DRIFT_TOL,
        "no_rss_growth": (tail[-1]["rss"] - head[-1]["rss"]) <= MEMORY_GROWTH,
        "no_traced_growth": (tail[-1]["traced"] - head[-1]["traced"]) <= MEMORY_GROWTH,
        "no_step_time_growth": numbers["step_time_us_last"] <= TIME_FACTOR * numbers["step_time_us_first"],
    }
    return {"scenario": soak.scenario, "method": soak.method, "steps": steps, "wall_s": wall,
            "statuses": statuses, **numbers, "checks": checks, "ok": all(checks.values())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", type=float, default=1.0, help="run this fraction of each soak's steps")
    parser.add_argument("--json", help="also write the results to this file")
    parser.add_argument("--no-tracemalloc", action="store_true", help="check RSS only (tracing slows Python)")
    args = parser.parse_args(argv)
    results = []
    for soak in SOAKS:
        steps = max(int(round(soak.steps * args.scale)), CHUNKS)
        result = run_soak(soak, steps, trace=not args.no_tracemalloc)
        results.append(result)
        print(json.dumps(result, indent=2), flush=True)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=2)
    return 0 if all(r["ok"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
