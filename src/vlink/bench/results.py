r"""The results file of a sweep: rows appended as runs finish, read back to resume."""

from __future__ import annotations

import csv
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from vlink.bench.config import COLUMNS, SweepConfigError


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
                return [parse_row(row) for row in reader]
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
        table = pa.Table.from_pylist([values], schema=arrow_schema())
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
        pq.write_table(pa.Table.from_pylist(list(latest.values()), schema=arrow_schema()), temporary)
        temporary.replace(self.path)
        for part in self.parts.glob("*.parquet"):
            part.unlink()
        self.parts.rmdir()


def arrow_schema() -> Any:
    import pyarrow as pa

    types = {"run_id": pa.string(), "scenario": pa.string(), "method": pa.string(), "seed": pa.int64(),
             "params": pa.string(), "status": pa.string(), "error": pa.string(), "steps": pa.int64(),
             "occluded_steps": pa.int64(), "collisions": pa.int64()}
    return pa.schema([(column, types.get(column, pa.float64())) for column in COLUMNS])


def parse_row(row: Mapping[str, str]) -> dict[str, Any]:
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


