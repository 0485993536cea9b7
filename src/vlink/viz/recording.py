r"""An in-process MeshCat window that keeps what a server would keep and writes the same static page."""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

import umsgpack

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    import meshcat
    from meshcat.servers.tree import SceneTree, find_node, walk

from vlink.viz.style import ViewerError


# -- an in-process MeshCat window ---------------------------------------------------
class RecordingWindow:
    """A MeshCat window that keeps the scene in memory, with no server.

    It stores what ``meshcat.servers.zmqserver`` stores for each command (objects,
    transforms, properties, the animation) and :meth:`get_scene` writes the page that
    the server's ``get_scene`` writes, so ``meshcat.Visualizer(window=RecordingWindow())
    .static_html()`` needs no process, no port and no network. Two differences from
    the server's page: commands are decoded synchronously in their tree order (the
    server's page starts one asynchronous ``fetch`` per command, whose completion order
    is not guaranteed, and an animation must find the objects it moves), and the
    animation comes last. Floats are packed in single precision (the viewer draws in
    single precision anyway), which halves the animation's size.
    """

    web_url: str | None = None

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command: Any) -> None:
        """Store a MeshCat command (``SetObject``, ``SetTransform``, ``SetProperty``, ...)."""
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")
        kind = data["type"]
        if kind == "set_animation":
            self.animation = packed
            return
        path = [part for part in data["path"].split("/") if part]
        if kind == "delete":
            if not path:
                self.tree = SceneTree()
                return
            parent = find_node(self.tree, path[:-1])
            parent.pop(path[-1], None)
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise ViewerError(f"unknown MeshCat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed commands that rebuild the scene, in the order the page runs them."""
        packed: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                packed.append(node.object)
            packed.extend(node.properties)
            if node.transform is not None:
                packed.append(node.transform)
        if self.animation is not None:
            packed.append(self.animation)
        return packed

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (MeshCat's viewer inline)."""
        viewer_js = (Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js").read_text()
        # "</script" inside the inline script would end it early.
        viewer_js = viewer_js.replace("</script", "<\\/script")
        commands = ",\n".join(f'"{base64.b64encode(packed).decode("ascii")}"' for packed in self.commands())
        return _PAGE.format(viewer_js=viewer_js, commands=commands)

    # The ViewerWindow interface that meshcat.Visualizer may call.
    def open(self) -> RecordingWindow:
        return self

    def wait(self) -> str:
        return "ok"

    def close(self) -> None:
        pass


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>vlink: MeshCat animation</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = [
{commands}
  ];
  for (var i = 0; i < commands.length; i++) {{
    var text = atob(commands[i]);
    var bytes = new Uint8Array(text.length);
    for (var j = 0; j < text.length; j++) bytes[j] = text.charCodeAt(j);
    viewer.handle_command_bytearray(bytes);
  }}
  window.vlink_commands_done = commands.length;
}})();
</script>
</body>
</html>
"""


