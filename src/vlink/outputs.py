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
import zipfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from vlink.exceptions import InvalidInput, OutputError, OutputExists

RUN_MARKER = ".vlink-run"


def prepare_run_folder(path: str | Path, force: bool = False) -> Path:
    """Create and claim the folder of a new run, or refuse to reuse an earlier run's.

    The claim is atomic: the run marker :data:`RUN_MARKER` is created with
    ``O_CREAT | O_EXCL``, so of two runs started at once on the same folder exactly
    one gets it (the other sees :class:`OutputExists`). Writing the marker also
    checks, before the run, that the folder is writable and has room.

    Args:
        path: The run folder.
        force: Reuse a folder that holds files (they are replaced as the run writes).

    Returns:
        The folder, created with its parents if needed.

    Raises:
        OutputExists: ``path`` holds files (or another run claimed it) and ``force`` is false.
        InvalidInput: ``path`` exists and is not a folder.
        OutputError: the folder cannot be created or written (read-only, full, no permission).
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InvalidInput("output folder", str(folder), "a folder path (a file is there)")
    try:
        if folder.is_dir() and any(folder.iterdir()) and not force:
            raise OutputExists(str(folder))
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        if isinstance(error, OutputExists):
            raise
        raise OutputError(str(folder), _reason(error)) from None
    marker = folder / RUN_MARKER
    if force:
        _write_marker(marker, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    else:
        try:
            _write_marker(marker, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        except FileExistsError:
            raise OutputExists(str(folder)) from None
    return folder


def claim_free_folder(path: str | Path) -> Path:
    """Claim ``path``, or the first of ``path-1``, ``path-2``, ... that no other run holds.

    Each candidate is claimed with :func:`prepare_run_folder` (atomic), so two runs
    started at once never share a folder.
    """
    folder = Path(path)
    candidate, index = folder, 0
    while True:
        try:
            return prepare_run_folder(candidate)
        except OutputExists:
            index += 1
            candidate = folder.with_name(f"{folder.name}-{index}")


def _write_marker(marker: Path, flags: int) -> None:
    """Create the run marker with ``flags`` and fill it; a full disk leaves no marker."""
    try:
        descriptor = os.open(marker, flags, 0o666)
    except FileExistsError:
        raise
    except OSError as error:
        raise OutputError(str(marker.parent), _reason(error)) from None
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
            handle.write("vlink run folder\n")
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as error:
        try:
            os.unlink(marker)
        except OSError:
            pass
        raise OutputError(str(marker.parent), _reason(error)) from None


def _reason(error: OSError) -> str:
    """The system's words for an OSError (``"No space left on device"``)."""
    return error.strerror or str(error)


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

    A run folder without ``log.npz`` but with the chunks a run streams as it goes
    (:data:`LOG_CHUNKS`; a run killed with SIGKILL, or stopped by a full disk) gives
    the log of every complete chunk.

    Args:
        path: The ``.npz`` file, or a run folder holding ``log.npz`` or ``log.chunks``.

    Raises:
        InvalidInput: no such file, or not a readable ``.npz``.
    """
    path = Path(path)
    if path.is_dir():
        if not (path / "log.npz").exists() and (path / LOG_CHUNKS).is_dir():
            return read_chunks(path / LOG_CHUNKS)
        path = path / "log.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise InvalidInput("log", str(path), "an existing log.npz file or run folder") from None
    except (OSError, ValueError) as error:
        raise InvalidInput("log", str(path), "a .npz file written by vlink", str(error)) from None


# -- the streamed log ----------------------------------------------------------------------------

# The folder, inside a run folder, of the log's chunks while the run goes on.
LOG_CHUNKS = "log.chunks"
# What the chunk folder holds besides the numbered chunks: the log's constant arrays.
LOG_EXTRAS = "extras.npz"
# Steps per chunk: memory holds at most this many steps of log (~3.4 KB each).
CHUNK_STEPS = 1_000


class LogWriter:
    """Streams a run's log to disk in chunks, then joins them into ``log.npz``.

    Memory holds one chunk at most; each chunk is written atomically (a complete
    ``NNNNNN.npz`` or none), so after a SIGKILL :func:`read_log` reads the folder
    up to the last complete chunk. :meth:`finish` joins the chunks one array at a
    time (memory: one column of the log, not the whole log) into ``log.npz`` and
    then removes them.

    Args:
        folder: The run folder.
        extras: The log's constant arrays (``link_sizes``, ``dt``), written first.

    Raises:
        OutputError: the chunk folder cannot be written.
    """

    def __init__(self, folder: str | Path, extras: Mapping[str, Any]) -> None:
        self.folder = Path(folder)
        self.chunks = self.folder / LOG_CHUNKS
        self.steps = 0
        self._count = 0
        try:
            self.chunks.mkdir(exist_ok=True)
        except OSError as error:
            raise OutputError(str(self.chunks), _reason(error)) from None
        self._write(self.chunks / LOG_EXTRAS, extras)

    def kept(self) -> str:
        """What is on disk, in words (for an error that stopped the run)."""
        if self.steps == 0:
            return ""
        return f"the log of the first {self.steps} steps in {str(self.chunks)!r} (vlink.outputs.read_log reads it)"

    def write(self, arrays: Mapping[str, Any]) -> None:
        """Write one chunk (arrays of equal length along axis 0).

        Raises:
            OutputError: the disk is full or read-only; the chunks written before stay.
        """
        steps = len(next(iter(arrays.values()), ()))
        if steps == 0:
            return
        self._write(self.chunks / f"{self._count:06d}.npz", arrays)
        self._count += 1
        self.steps += steps

    def finish(self) -> Path:
        """Join the chunks into ``log.npz`` (atomically) and remove them.

        Raises:
            OutputError: ``log.npz`` could not be written; the chunks are kept.
        """
        target = self.folder / "log.npz"
        files = sorted(self.chunks.glob("[0-9]*.npz"))
        try:
            with atomic_open(target, "wb") as handle, zipfile.ZipFile(handle, "w", allowZip64=True) as archive:
                names: list[str] = []
                if files:
                    with np.load(files[0], allow_pickle=False) as first:
                        names = list(first.files)
                for name in names:
                    parts = []
                    for file in files:
                        with np.load(file, allow_pickle=False) as data:
                            parts.append(data[name])
                    _add_array(archive, name, np.concatenate(parts))
                with np.load(self.chunks / LOG_EXTRAS, allow_pickle=False) as extras:
                    for name in extras.files:
                        if name not in names:
                            _add_array(archive, name, extras[name])
        except OSError as error:
            raise OutputError(str(target), _reason(error), self.kept()) from None
        for file in [*files, self.chunks / LOG_EXTRAS]:
            file.unlink(missing_ok=True)
        try:
            self.chunks.rmdir()
        except OSError:
            pass  # something else is in there: leave it (vlink never deletes what it did not write)
        return target

    def _write(self, path: Path, arrays: Mapping[str, Any]) -> None:
        try:
            write_npz(path, arrays)
        except OSError as error:
            raise OutputError(str(path), _reason(error), self.kept()) from None


def _add_array(archive: zipfile.ZipFile, name: str, array: np.ndarray) -> None:
    """One ``name.npy`` member, as ``numpy.savez`` writes it."""
    with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
        np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def read_chunks(chunks: str | Path) -> dict[str, np.ndarray]:
    """The log held by a chunk folder (:data:`LOG_CHUNKS`): every complete chunk, joined.

    Raises:
        InvalidInput: the folder holds no readable extras.
    """
    chunks = Path(chunks)
    log = read_log(chunks / LOG_EXTRAS)
    parts: dict[str, list[np.ndarray]] = {}
    for file in sorted(chunks.glob("[0-9]*.npz")):
        for name, array in read_log(file).items():
            parts.setdefault(name, []).append(array)
    log.update({name: np.concatenate(arrays) for name, arrays in parts.items()})
    return log


def confined_folder(value: Any, root: str | Path | None = None, length: int = 200) -> Path:
    """A relative folder path that stays under ``root`` (default: the working directory).

    The rule for a scenario file's ``output.folder``: a scenario must not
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
