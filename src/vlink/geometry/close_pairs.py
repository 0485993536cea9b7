r"""An update's close pairs: their rate rows and values as arrays at once, their records when first read.

A distance engine's :meth:`~vlink.geometry.DistanceEngine.update` gives one
:class:`~vlink.Proximity` per close pair (points, normal, distance, rate row, lazily
the point Jacobians). A control step's compiled assembly (:mod:`vlink.tasks.compiled_assembly`)
reads only each pair's rate row :math:`v^T (J_H - J_P)` (eq. 7), distance, obstacle rate,
kind and fraction, so the compiled engine (:class:`vlink.GeometryModelQuery`) hands those over
as two arrays and makes the records only when something reads them (a task's own
``compute_*``, the simulation's metrics, the user): issue 15, no per-step objects the
caller did not ask for. An engine that only gives records is read through
:meth:`ClosePairs.of_records`, the same arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from vlink.geometry.proximity import Proximity

# values[:, 0]: a pair's kind, by its Proximity.kind.
ROBOT_PAIR, LINE_OF_SIGHT_PAIR = 0, 1
KIND_CODES = {"robot": ROBOT_PAIR, "line_of_sight": LINE_OF_SIGHT_PAIR}


class ClosePairs:
    """The close pairs of one update, in the order of its records.

    Args:
        rows: Each pair's ``distance_rate_row``, ``(count, nv)`` (made read-only here).
        values: The :attr:`values` array, or a function that makes it (called at the first read).
        records: The pairs' records, or a function that makes them (called at the first :meth:`records`).

    Attributes:
        rows: ``(count, nv)``, read-only: each pair's ``distance_rate_row``.
        values: ``(count, 4)``, read-only: each pair's kind (:data:`KIND_CODES`), ``distance``,
            ``obstacle_rate`` and ``fraction`` (0 where it has none); made when first read.
    """

    __slots__ = ("rows", "_values", "_records")

    def __init__(self, rows: np.ndarray, values: np.ndarray | Callable[[], np.ndarray],
                 records: Callable[[], Sequence[Proximity]] | Sequence[Proximity]) -> None:
        rows.setflags(write=False)
        self.rows = rows
        if isinstance(values, np.ndarray):
            values.setflags(write=False)
        # Each the made value, or the function that makes it (kept until it returns: an interrupted
        # make is made again at the next read).
        self._values = values
        self._records = records if callable(records) else tuple(records)

    @property
    def values(self) -> np.ndarray:
        values = self._values
        if not isinstance(values, np.ndarray):
            values = values()
            values.setflags(write=False)
            self._values = values
        return values

    @classmethod
    def of_records(cls, records: Sequence[Proximity], nv: int) -> ClosePairs:
        """The arrays of ``records`` (an engine that gives records only), each pair's numbers as it has them."""
        count = len(records)
        rows = np.array([pair.distance_rate_row for pair in records], dtype=float).reshape(count, nv)
        values = np.array([value for pair in records for value in (
            KIND_CODES[pair.kind], pair.distance, pair.obstacle_rate, pair.fraction or 0.0)], dtype=float)
        values = values.reshape(count, 4)
        return cls(rows, values, records)

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    def records(self) -> tuple[Proximity, ...]:
        """One :class:`~vlink.Proximity` per pair (made at the first call, then the same objects)."""
        records = self._records
        if not isinstance(records, tuple):
            records = self._records = tuple(records())
        return records


def no_pairs(nv: int) -> ClosePairs:
    """The close pairs of an update that found none."""
    return ClosePairs(np.zeros((0, nv)), np.zeros((0, 4)), ())
