r"""The server process's entry point: ``python -m vlink.viz.serve serve --host 127.0.0.1 --parent PID``."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Sequence
from typing import Any

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    from meshcat.servers import zmqserver

from vlink.viz.style import LOOPBACK, PARENT_POLL_PERIOD


# -- the server process (python -m vlink.viz.serve serve) ---------------------------------
def _serve(host: str, port: int | None, parent: int | None) -> None:
    """Run MeshCat's ZeroMQ/websocket bridge with every port bound to ``host``."""
    import tornado.ioloop
    import tornado.web

    class HostApplication(tornado.web.Application):
        bind_host = host

        def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
            return super().listen(port, address=self.bind_host, **kwargs)

    class HostBridge(zmqserver.ZMQWebSocketBridge):
        # MeshCat's bridge binds ZeroMQ to ``host`` but calls ``app.listen(port)``,
        # which binds every interface; this application binds ``host`` only.
        def make_app(self) -> tornado.web.Application:
            return HostApplication([
                (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
                 {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ])

    bridge = HostBridge(host=host, port=port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nothing reads stdout from now on: a full pipe must not block the server.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    if parent is not None:
        def check_parent() -> None:
            if os.getppid() != parent:  # vlink died without stopping us
                tornado.ioloop.IOLoop.current().stop()

        tornado.ioloop.PeriodicCallback(check_parent, 1000 * PARENT_POLL_PERIOD).start()
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m vlink.viz.serve", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    serve = commands.add_parser("serve", help="run a MeshCat server bound to one host (127.0.0.1 by default)")
    serve.add_argument("--host", default=LOOPBACK)
    serve.add_argument("--port", type=int, default=None, help="HTTP port; default: the first free one from 7000")
    serve.add_argument("--parent", type=int, default=None, help="exit when this process is no longer the parent")
    args = parser.parse_args(argv)
    if args.command == "serve":
        _serve(args.host, args.port, args.parent)


if __name__ == "__main__":
    main()
