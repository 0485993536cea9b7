"""Run folders and atomic writes: nothing half-written, no earlier run overwritten.

Every file is written to a temporary file in the same folder, flushed to disk,
then moved over the final name with :func:`os.replace` (atomic on POSIX and
Windows): a reader sees the old file or the new one, never a torn one, and an
interrupted run leaves no partial file under the final name.

A run folder holds a marker file :data:`RUN_MARKER`. :func:`prepare_run_folder`
refuses a folder that already holds files unless ``force`` is given; with
``force`` it keeps the folder and the new run's files replace the old ones (other
files are left alone: vlink never deletes a folder).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from vlink.exceptions import InvalidInput, OutputExists

RUN_MARKER = ".vlink-run"


def prepare_run_folder(path: str | Path, force: bool = False) -> Path:
    """Create the folder of a new run, or refuse to reuse an earlier run's.

    Args:
        path: The run folder.
        force: Reuse a folder that holds files (they are replaced as the run writes).

    Returns:
        The folder, created with its parents if needed.

    Raises:
        OutputExists: ``path`` holds files and ``force`` is false.
        InvalidInput: ``path`` exists and is not a folder.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InvalidInput("output folder", str(folder), "a folder path (a file is there)")
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise OutputExists(str(folder))
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / RUN_MARKER, "vlink run folder\n")
    return folder


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success it replaces ``path``.

    Args:
        path: The final file.
        mode: ``"w"`` (text, UTF-8) or ``"wb"``.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    if mode not in ("w", "wb"):
        raise InvalidInput("mode", mode, "'w' or 'wb'")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, mode, encoding="utf-8" if mode == "w" else None) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file 0600; give it the permissions a plain open() would.
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return Path(path)


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON atomically (indented, keys in insertion order).

    Raises:
        InvalidInput: ``data`` holds NaN or inf (JSON has none; use ``None``), or
            something JSON cannot hold. Nothing is written then.
    """
    try:
        text = json.dumps(data, indent=2, allow_nan=False, default=_json_default)
    except (ValueError, TypeError) as error:
        raise InvalidInput("JSON data", type(data).__name__, "JSON values without NaN/inf (null instead)",
                           str(error)) from None
    return write_text(path, text + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def write_npz(path: str | Path, arrays: Mapping[str, Any], compressed: bool = False) -> Path:
    """Write arrays to a ``.npz`` file atomically (no pickled objects).

    Args:
        path: The final file (should end in ``.npz``).
        arrays: Name -> array-like; object arrays are refused so the file loads
            with ``allow_pickle=False``.
        compressed: Use ``numpy.savez_compressed``.
    """
    converted = {}
    for name, value in arrays.items():
        array = np.asarray(value)
        if array.dtype == object:
            raise InvalidInput(f"arrays[{name!r}]", "an object array", "numeric, bool or string arrays")
        converted[name] = array
    save: Callable[..., None] = np.savez_compressed if compressed else np.savez
    with atomic_open(path, "wb") as handle:  # a file object: numpy adds no ".npz" to the temporary name
        save(handle, **converted)
    return Path(path)


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run's ``log.npz`` (or its folder) into a dict of arrays.

    Args:
        path: The ``.npz`` file, or a run folder holding ``log.npz``.

    Raises:
        InvalidInput: no such file, or not a readable ``.npz``.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "log.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise InvalidInput("log", str(path), "an existing log.npz file or run folder") from None
    except (OSError, ValueError) as error:
        raise InvalidInput("log", str(path), "a .npz file written by vlink", str(error)) from None


def confined_folder(value: Any, root: str | Path | None = None, length: int = 200) -> Path:
    """A relative folder path that stays under ``root`` (default: the working directory).

    The rule for a scenario file's ``output.folder`` (issue 16): a scenario must not
    make vlink write anywhere but under the directory it is run from, so the path is
    relative, has no ``..``, and its resolved form (every symlink followed) is still
    under ``root``; only the command line's ``--out`` may point elsewhere.

    Returns:
        The resolved folder.

    Raises:
        InvalidInput: an absolute path, ``..``, a symlink leading out, a NUL, or more
            than ``length`` characters.
    """
    allowed = (f"a relative folder path under the working directory, at most {length} characters, without '..' "
               "or a symlink leading out (only the command line's --out may point elsewhere)")
    if not isinstance(value, str) or not value or len(value) > length or "\x00" in value:
        raise InvalidInput("output folder", value, allowed)
    path = Path(value)
    if path.is_absolute() or ".." in path.parts or any(len(part) > 255 for part in path.parts):
        raise InvalidInput("output folder", value, allowed)
    base = Path.cwd() if root is None else Path(root)
    base = base.resolve()
    resolved = (base / path).resolve()
    if not resolved.is_relative_to(base):
        raise InvalidInput("output folder", value, allowed, f"it resolves to {str(resolved)!r}")
    return resolved
