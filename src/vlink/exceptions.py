"""The one error tree of vlink.

Every error vlink raises on purpose is a :class:`VlinkError`. Errors about what
the user passed also derive from :class:`ValueError` (or :class:`KeyError`,
:class:`FileNotFoundError`) so that generic handlers keep working. Each class
carries the offending value and what is allowed, as attributes, and says both in
its message.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class VlinkError(Exception):
    """Root of every error raised by vlink."""


class InvalidInput(VlinkError, ValueError):
    """A value given to vlink is malformed or out of range.

    Attributes:
        name: What the value is (argument, key or field name).
        value: The offending value.
        allowed: What would have been accepted, in words.
    """

    def __init__(self, name: str, value: Any, allowed: str, detail: str = "") -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        message = f"invalid {name}: {value!r}; allowed: {allowed}"
        if detail:
            message += f" ({detail})"
        super().__init__(message)


class NameNotFound(VlinkError, KeyError):
    """A name (robot, frame, solver, task, backend, ...) is not known.

    Attributes:
        kind: What sort of name was looked up ("robot", "frame", ...).
        name: The name asked for.
        available: The names that exist.
        suggestions: The available names closest to ``name`` (a typo's likely meaning).
    """

    def __init__(self, kind: str, name: str, available: Iterable[str], hint: str = "") -> None:
        self.kind = kind
        self.name = name
        self.available = sorted(str(a) for a in available)
        self.suggestions = difflib.get_close_matches(str(name), self.available, n=3, cutoff=0.6)
        shown = ", ".join(self.available[:60])
        if len(self.available) > 60:
            shown += f", ... ({len(self.available)} in all)"
        message = f"unknown {kind} {name!r}"
        if self.suggestions:
            message += "; did you mean " + " or ".join(repr(s) for s in self.suggestions) + "?"
        message += f"; available: {shown or '(none)'}"
        if hint:
            message += f". {hint}"
        super().__init__(message)

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class RobotNotFound(NameNotFound):
    """A robot name that is neither bundled, nor in example-robot-data, nor a file."""

    def __init__(self, name: str, available: Iterable[str]) -> None:
        super().__init__(
            "robot",
            name,
            available,
            hint="pass a bundled name, an example-robot-data name or the path of a URDF file",
        )


class FrameNotFound(NameNotFound):
    """A frame name that the model does not have."""

    def __init__(self, name: str, available: Iterable[str]) -> None:
        super().__init__("frame", name, available)


class BackendNotFound(NameNotFound):
    """A QP backend that is unknown or not installed."""


class ModelFileError(VlinkError, FileNotFoundError):
    """A robot or mesh file is missing or does not parse.

    Attributes:
        path: The file in question.
        reason: Why it could not be used.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot use model file {self.path!r}: {reason}")

    def __str__(self) -> str:
        return str(self.args[0])


class SingularConfiguration(VlinkError, ArithmeticError):
    """A geometric inverse is undefined at this configuration (e.g. range -> 0).

    Attributes:
        quantity: What became singular.
        value: Its value.
        threshold: The smallest value vlink accepts.
    """

    def __init__(self, quantity: str, value: float, threshold: float, detail: str = "") -> None:
        self.quantity = quantity
        self.value = value
        self.threshold = threshold
        message = f"singular configuration: {quantity} = {value!r} is below {threshold!r}"
        if detail:
            message += f" ({detail})"
        super().__init__(message)


class ModelMismatch(VlinkError, ValueError):
    """An object built for one model was used with another."""


class SolverError(VlinkError):
    """A solver could not produce a command."""


class InfeasibleProblem(SolverError):
    """Hard bounds or constraints cannot be met (raised only in strict mode).

    Attributes:
        level: Index of the priority level where it happened (None for the bounds).
        violation: The least violation found, in the problem's units.
        solution: The least-violating solution, when one exists.
    """

    def __init__(self, level: int | None, violation: float, solution: Any = None) -> None:
        self.level = level
        self.violation = violation
        self.solution = solution
        where = "hard bounds" if level is None else f"level {level}"
        super().__init__(f"infeasible {where}: least violation {violation:.3g}")


class ScenarioError(VlinkError, ValueError):
    """A scenario file is malformed or holds a bad value.

    Attributes:
        path: The scenario file.
        key: The dotted key at fault (e.g. ``robot.q0``), or "" for the file itself.
        value: The offending value.
        allowed: What would have been accepted.
    """

    def __init__(self, path: str, key: str, value: Any, allowed: str) -> None:
        self.path = str(path)
        self.key = key
        self.value = value
        self.allowed = allowed
        where = f"key {key!r}" if key else "file"
        super().__init__(f"{self.path}: {where}: got {value!r}; allowed: {allowed}")


class OutputExists(VlinkError, FileExistsError):
    """An output folder from an earlier run exists and ``force`` was not given."""

    def __init__(self, path: str) -> None:
        self.path = str(path)
        super().__init__(f"output folder {self.path!r} exists; pass --force (force=True) to overwrite it")

    def __str__(self) -> str:
        return str(self.args[0])


class OutputError(VlinkError, OSError):
    """An output could not be written: a read-only or full disk, no permission.

    Attributes:
        path: The file or folder that could not be written.
        reason: The system's words (``"No space left on device"``, ...).
        kept: What was written before and is still there, in words (``""``: nothing).
    """

    def __init__(self, path: str, reason: str, kept: str = "") -> None:
        self.path = str(path)
        self.reason = reason
        self.kept = kept
        message = f"cannot write {self.path!r}: {reason}"
        message += f"; kept: {kept}" if kept else "; nothing was written"
        super().__init__(message)

    def __str__(self) -> str:
        return str(self.args[0])


class CollisionError(VlinkError, RuntimeError):
    """Coal could not compute a distance between two shapes (every fallback failed).

    Attributes:
        body: Name of the first shape (robot geometry or line of sight).
        obstacle: Name of the second shape.
        reason: What went wrong.
    """

    def __init__(self, body: str, obstacle: str, reason: str) -> None:
        self.body = body
        self.obstacle = obstacle
        self.reason = reason
        super().__init__(f"distance between {body!r} and {obstacle!r} failed: {reason}")
