r"""The live viewer: a MeshCat server on 127.0.0.1 and a scene that follows the run step by step."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    import meshcat

from vlink.model.virtual_link import Chain
from vlink.viz.scene import Scene
from vlink.viz.server import (
    OPEN_VIEWERS,
    VIEWERS_LOCK,
    ServerProcess,
    ServerWindow,
    install_signal_handlers,
    restore_signal_handlers,
)
from vlink.viz.style import LOOPBACK, REQUEST_TIMEOUT, ViewerError


class LiveViewer:
    """A MeshCat viewer that follows a run as it goes (``vlink run FILE --viz``).

    Without ``zmq_url`` it starts a MeshCat server of its own, which listens on
    ``host`` only (127.0.0.1 by default: the HTTP/websocket port and the ZeroMQ port),
    and stops it on :meth:`close`, at the end of a ``with`` block, when Python exits and
    on SIGINT/SIGTERM (the handlers that were installed before are called afterwards).
    With ``zmq_url`` it connects to a running server and leaves it running.

    Args:
        chain: The robot with its virtual links.
        world: The obstacles (a world with ``obstacles``, a sequence, or ``None``).
        zmq_url: ZeroMQ URL of a running MeshCat server (``tcp://127.0.0.1:6000``), or
            ``None`` to start one.
        host: Address the started server binds to. Anything but loopback exposes the
            viewer (and the scene) to the network.
        port: HTTP port of the started server; by default the first free one from 7000.
        frustum: Whether to draw the cameras' fields of view.
        print_url: Whether to print the URL to open.
        realtime: If true, :meth:`update` waits so that simulated time runs no faster
            than the wall clock.
        timeout: Time in [s] to wait for the server's answer to one command; past
            it, :class:`ViewerError`.
        appear_times: Per obstacle, the time [s] it appears at (``None``: from the start).

    Attributes:
        url: The page to open in a browser.
        zmq_url: The server's ZeroMQ URL.
        server_pid: Process id of the server this viewer started, else ``None``.
        scene: The :class:`Scene` drawn in the viewer.
    """

    def __init__(
        self,
        chain: Chain,
        world: Any = None,
        zmq_url: str | None = None,
        *,
        host: str = LOOPBACK,
        port: int | None = None,
        frustum: bool = True,
        print_url: bool = True,
        realtime: bool = False,
        timeout: float = REQUEST_TIMEOUT,
        appear_times: Sequence[float | None] | None = None,
    ) -> None:
        self._server: ServerProcess | None = None
        self._window: ServerWindow | None = None
        self._closed = False
        self._framed = False
        self.realtime = bool(realtime)
        self._clock: tuple[float, float] | None = None
        with VIEWERS_LOCK:
            OPEN_VIEWERS.add(self)
            install_signal_handlers()
        try:
            if zmq_url is None:
                self._server = ServerProcess(host=host, port=port)
                zmq_url = self._server.zmq_url
            self._window = ServerWindow(zmq_url, timeout=float(timeout))
            self.zmq_url = zmq_url
            self.url = str(self._window.web_url)
            self.scene = Scene(
                chain, world, viewer=meshcat.Visualizer(window=self._window), frustum=frustum, appear_times=appear_times
            )
            self.scene.frame_view(chain.neutral())
        except BaseException:
            self.close()
            raise
        if print_url:
            print(f"vlink: MeshCat viewer at {self.url}", flush=True)

    @property
    def server_pid(self) -> int | None:
        return None if self._server is None else self._server.pid

    @property
    def closed(self) -> bool:
        return self._closed

    def update(self, q: Any, visible: Any = None, t: float = 0.0, target: Any = None) -> None:
        """Draw the run at one step.

        Args:
            q: Extended configuration (``chain.model.nq``).
            visible: Per virtual link, whether the camera sees the target (green/red).
            t: Simulated time in [s] (moving obstacles; pacing when ``realtime``).
            target: True target positions (L, 3) [m]; by default the virtual links' ends.
        """
        if self._closed:
            raise ViewerError("the live viewer is closed")
        if self.realtime:
            now = time.monotonic()
            if self._clock is None:
                self._clock = (now, float(t))
            else:
                delay = (float(t) - self._clock[1]) - (now - self._clock[0])
                if delay > 0.0:
                    time.sleep(delay)
        self.scene.display(q, visible, t, target)
        if not self._framed:  # look at the run where it starts
            self._framed = True
            self.scene.frame_view(q, target)

    def on_step(self, k: int, record: Mapping[str, Any]) -> None:
        """:meth:`update` from one step's record: ``Simulation.run(on_step=viewer.on_step)``.

        Args:
            k: Step number (unused).
            record: The step's log entries: ``q``, ``visible``, ``t``, ``target``.
        """
        self.update(record["q"], record.get("visible"), float(record.get("t", 0.0)), record.get("target"))

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._window is not None:
            self._window.close()
        if self._server is not None:
            self._server.stop()
        with VIEWERS_LOCK:
            OPEN_VIEWERS.discard(self)
            if not OPEN_VIEWERS:
                restore_signal_handlers()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else getattr(self, "url", "starting")
        return f"LiveViewer({state})"


