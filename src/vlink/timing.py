"""Where a control step spends its time: a per-phase timer the controller fills.

Benchmarks and profiles pass a :class:`PhaseTimer` to :class:`vlink.Controller`
(``timer=``) instead of wrapping vlink's functions: the controller times its own
phases, in wall time and thread CPU time:

- ``"state"``: kinematics and distances (:meth:`vlink.State.update`), which
  includes ``"distances"``: the distance engine's update alone;
- ``"assembly"``: the solver's levels built from the stack;
- ``"bounds"``: the hard bounds (``hqp`` only);
- ``"solve"``: the solver itself;
- ``"step"``: the whole :meth:`vlink.Controller.step`.

Phases nest (``"state"`` contains ``"distances"``, ``"step"`` contains them all),
so they are not summed. Without a timer the controller pays for none of this.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from contextlib import AbstractContextManager, nullcontext

from vlink.exceptions import InvalidInput

PHASES = ("state", "distances", "assembly", "bounds", "solve", "step")


class PhaseTimer:
    """Durations of named phases: of the last step, and every step's, in [s].

    Args:
        phases: The phases to time (names of :data:`PHASES`); ``None`` (default)
            times every phase. A benchmark that reads only ``"step"`` times only it,
            so the step's own figure does not carry the clocks of the phases
            nested in it (a few microseconds per step).

    Attributes:
        phases: The timed phases (a frozenset).
        last_wall, last_cpu: phase -> wall / thread CPU time of its last run [s].
        wall, cpu: phase -> list of every run's wall / thread CPU time [s].

    Raises:
        InvalidInput: a name in ``phases`` that is not a phase.
    """

    def __init__(self, phases: Iterable[str] | None = None) -> None:
        chosen = PHASES if phases is None else tuple([phases] if isinstance(phases, str) else phases)
        for name in chosen:
            if name not in PHASES:
                raise InvalidInput("phases", name, f"names of vlink.timing.PHASES {PHASES}")
        self.phases = frozenset(chosen)
        self.last_wall: dict[str, float] = {}
        self.last_cpu: dict[str, float] = {}
        self.wall: dict[str, list[float]] = {}
        self.cpu: dict[str, list[float]] = {}

    def phase(self, name: str) -> AbstractContextManager[None]:
        """Time the block as phase ``name`` (a no-op context if ``name`` is not timed)."""
        if name not in self.phases:
            return _UNTIMED
        return _Timed(self, name)

    def _record(self, name: str, wall: float, cpu: float) -> None:
        self.last_wall[name], self.last_cpu[name] = wall, cpu
        self.wall.setdefault(name, []).append(wall)
        self.cpu.setdefault(name, []).append(cpu)

    def clear(self) -> None:
        """Forget every recorded time."""
        for store in (self.last_wall, self.last_cpu, self.wall, self.cpu):
            store.clear()

    def __repr__(self) -> str:
        shown = ", ".join(f"{name}={1e6 * value:.0f}us" for name, value in self.last_wall.items())
        return f"PhaseTimer({shown})"


class _Timed:
    """One timed run of a phase: the clocks read on entry and on exit (an exception too), then recorded.

    A small class rather than a generator-based context manager: the step's own time carries less
    of its timer's bookkeeping (a benchmark reads it)."""

    __slots__ = ("timer", "name", "wall", "cpu")

    def __init__(self, timer: PhaseTimer, name: str) -> None:
        self.timer, self.name = timer, name

    def __enter__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.thread_time()

    def __exit__(self, *exception: object) -> None:
        wall, cpu = time.perf_counter() - self.wall, time.thread_time() - self.cpu
        self.timer._record(self.name, wall, cpu)


# A phase not timed: one shared no-op context (nullcontext can be entered any number of times).
_UNTIMED: AbstractContextManager[None] = nullcontext()
