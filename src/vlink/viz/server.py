r"""The MeshCat server process a live viewer starts: bound to loopback, stopped with vlink, on signals and when orphaned."""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import TYPE_CHECKING, Any

import zmq

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    from meshcat.visualizer import ViewerWindow

if TYPE_CHECKING:  # the registry holds live viewers; live.py imports this module
    from vlink.viz.live import LiveViewer
from vlink.viz.style import (
    LOOPBACK,
    REQUEST_TIMEOUT,
    SERVER_START_TIMEOUT,
    SERVER_STOP_TIMEOUT,
    ViewerError,
)


# -- the live viewer ----------------------------------------------------------------
class ServerWindow(ViewerWindow):
    """MeshCat's client window, with time-outs so that a dead server cannot hang vlink."""

    def __init__(self, zmq_url: str, timeout: float = REQUEST_TIMEOUT) -> None:
        self._timeout_ms = int(1000 * timeout)
        self._sockets: list[zmq.Socket] = []
        with contextlib.redirect_stdout(io.StringIO()):  # ViewerWindow prints its URL; vlink prints its own
            try:
                super().__init__(zmq_url=zmq_url, start_server=False, server_args=[])
            except zmq.ZMQError as error:
                self.close()
                raise ViewerError(f"no MeshCat server answered at {zmq_url} within {timeout} s") from error

    def connect_zmq(self) -> None:
        for socket in self._sockets:
            socket.close(linger=0)
        super().connect_zmq()
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self._sockets = [self.zmq_socket]

    def send(self, command: Any) -> None:
        try:
            super().send(command)
        except zmq.ZMQError as error:
            raise ViewerError(f"the MeshCat server at {self.zmq_url} did not answer: {error}") from error

    def close(self) -> None:
        for socket in self._sockets:
            socket.close(linger=0)
        self._sockets = []


class ServerProcess:
    """A MeshCat server process started by vlink, bound to one host."""

    def __init__(self, host: str = LOOPBACK, port: int | None = None) -> None:
        self.host = host
        command = [sys.executable, "-u", "-m", "vlink.viz.serve", "serve", "--host", host, "--parent", str(os.getpid())]
        if port is not None:
            command += ["--port", str(int(port))]
        self._stderr = tempfile.TemporaryFile()
        # A session of its own: Ctrl-C reaches vlink, which then stops the server.
        self.process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._stderr, start_new_session=True
        )
        try:
            lines = self._read_lines(2, SERVER_START_TIMEOUT)
            self.zmq_url = _after(lines[0], "zmq_url=")
            self.web_url = _after(lines[1], "web_url=")
        except BaseException:
            self.stop()
            raise

    @property
    def pid(self) -> int:
        return int(self.process.pid)

    def _read_lines(self, count: int, timeout: float) -> list[str]:
        if self.process.stdout is None:
            raise ViewerError("the MeshCat server's output is not readable")
        lines: list[str] = []
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            while len(lines) < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or not selector.select(remaining):
                    raise ViewerError(f"the MeshCat server gave no URL within {timeout} s{self._output()}")
                line = self.process.stdout.readline().decode("utf-8", "replace")
                if not line:
                    raise ViewerError(f"the MeshCat server exited with code {self.process.wait()}{self._output()}")
                if line.startswith(("zmq_url=", "web_url=")):
                    lines.append(line.strip())
        return lines

    def _output(self) -> str:
        self._stderr.seek(0)
        text = self._stderr.read().decode("utf-8", "replace").strip()
        return f"; its output:\n{text}" if text else ""

    def stop(self) -> None:
        """Stop the process (SIGTERM, then SIGKILL) and wait for it."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(SERVER_STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        self._stderr.close()


def _after(line: str, prefix: str) -> str:
    if not line.startswith(prefix):
        raise ViewerError(f"the MeshCat server printed {line!r}, expected a line starting with {prefix!r}")
    return line[len(prefix):]


# Live viewers to close at exit or on a signal, and the signal handlers they replaced.
OPEN_VIEWERS: set[LiveViewer] = set()
_PREVIOUS_HANDLERS: dict[int, Any] = {}
# Re-entrant: a signal handler closing the viewers may run while the main thread holds it.
VIEWERS_LOCK = threading.RLock()
_HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _close_all() -> None:
    for viewer in list(OPEN_VIEWERS):
        viewer.close()


atexit.register(_close_all)


def on_signal(signum: int, frame: Any) -> None:
    # Read the handler to chain to first: closing the last viewer restores (and so
    # forgets) the saved handlers, and reading after it made SIGTERM kill vlink
    # before the CLI's handler could write the log.
    previous = _PREVIOUS_HANDLERS.get(signum, signal.SIG_DFL)
    _close_all()
    if callable(previous):
        previous(signum, frame)
    elif previous == signal.SIG_IGN:
        return
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:  # the default action: die of the same signal
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def install_signal_handlers() -> None:
    if threading.current_thread() is not threading.main_thread():
        return  # signal handlers can only be set from the main thread; atexit still applies
    for signum in _HANDLED_SIGNALS:
        if signum in _PREVIOUS_HANDLERS:
            continue
        current = signal.getsignal(signum)
        if current is on_signal:
            continue
        _PREVIOUS_HANDLERS[signum] = current
        signal.signal(signum, on_signal)


def restore_signal_handlers() -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    for signum, previous in list(_PREVIOUS_HANDLERS.items()):
        if signal.getsignal(signum) is on_signal:
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)
        del _PREVIOUS_HANDLERS[signum]


