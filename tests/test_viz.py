"""MeshCat scene, animation.html and the loopback-only live server (no browser: see test_viz_browser.py).

The scene is checked through what MeshCat would draw: the objects, transforms and
properties that :class:`vlink.viz.RecordingWindow` stores, and the commands (with the
animation's tracks) packed in the written ``animation.html``.
"""

from __future__ import annotations

import base64
import contextlib
import html.parser
import ipaddress
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import vlink
from vlink import viz

# The initial pose of the brief: Samm's camera at (0.599, 0, 1.104) looking along +x.
SAMM_Q0 = np.array([0.0, 0.15005, 0.0, 0.0, 1.221730, -3.368485, 0.0, 0.575959, -1.570796])
# Another pose: the base moved and the arm bent, so that every visual moves but the base's.
SAMM_Q1 = SAMM_Q0 + np.array([0.4, -0.3, 0.3, 0.5, -0.35, 0.3, 0.4, 0.2, 0.5])
TARGET = np.array([2.5, 0.0, 1.1])  # [m]

POSE_TOLERANCE = 1e-5  # [m] on transforms read back from single-precision commands
MAX_ANIMATION_BYTES = 5_000_000  # for a 20 s samm run at dt = 0.01 s
PROCESS_GONE_TIMEOUT = 5.0  # [s]


# -- stand-in obstacles with the attributes of vlink.obstacles (it may not exist yet) --------
@dataclass(frozen=True)
class StandIn:
    kind: str
    name: str
    position: tuple[float, float, float]
    radius: float = 0.1
    length: float = 1.0
    size: tuple[float, float, float] = (0.2, 0.2, 0.2)
    vertices: Any = None
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def pose_at(self, t: float) -> pin.SE3:
        return pin.SE3(self.rotation, np.asarray(self.position) + t * np.asarray(self.velocity))


@dataclass(frozen=True)
class StandInWorld:
    obstacles: tuple[StandIn, ...]


def stand_in_world() -> StandInWorld:
    """One obstacle of every kind; the pole sits on the line of sight, the ball moves."""
    tilted = pin.rpy.rpyToMatrix(0.3, 0.2, 0.1)
    cube = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)])
    return StandInWorld((
        StandIn("cylinder", "pole", (1.6, 0.3, 0.9), radius=0.08, length=1.8),
        StandIn("sphere", "ball", (1.2, -0.5, 1.2), radius=0.1, velocity=(0.0, 0.3, 0.0)),
        StandIn("box", "crate", (2.0, -0.6, 0.3), size=(0.4, 0.3, 0.6), rotation=tilted),
        StandIn("capsule", "bar", (1.0, 0.8, 1.0), radius=0.06, length=0.6),
        StandIn("mesh", "rock", (1.8, 0.9, 0.4), vertices=cube),
    ))


def samm_run_log(chain: vlink.Chain, duration: float = 2.0, dt: float = 0.01, blocked: tuple[float, float] = (1.0, np.inf)) -> dict[str, np.ndarray]:
    """A run's log (LOG CONTRACT keys t, q, q_robot, visible, occluded, target) for a synthetic trajectory.

    q goes from SAMM_Q0 to SAMM_Q1 (linearly), the target drifts sideways, and the
    target is not visible for t in ``blocked`` [s].
    """
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    q_robot = SAMM_Q0 + np.outer(t / duration, SAMM_Q1 - SAMM_Q0)
    target = TARGET + np.outer(np.sin(t), [0.0, 0.2, 0.0])
    q = np.array([chain.configuration(q_robot[i], target[i]) for i in range(len(t))])
    occluded = (t >= blocked[0]) & (t < blocked[1])
    return {
        "t": t,
        "q": q,
        "q_robot": q_robot,
        "visible": ~occluded[:, None],
        "occluded": occluded[:, None],
        "target": target[:, None, :],
        "los_clearance": np.where(occluded, -0.01, 0.2)[:, None],
    }


# -- reading MeshCat commands back ---------------------------------------------------------
def node(window: viz.RecordingWindow, path: str):
    current = window.tree
    for part in path.strip("/").split("/"):
        assert part in current, f"no node {path!r} in the scene (missing {part!r})"
        current = current[part]
    return current


def unpacked_object(window: viz.RecordingWindow, path: str) -> dict[str, Any]:
    packed = node(window, path).object
    assert packed is not None, f"node {path!r} holds no object"
    return umsgpack.unpackb(packed)["object"]


def transform(window: viz.RecordingWindow, path: str) -> np.ndarray:
    packed = node(window, path).transform
    assert packed is not None, f"node {path!r} has no transform"
    return np.array(umsgpack.unpackb(packed)["matrix"], dtype=float).reshape(4, 4).T


def page_commands(page: str) -> list[dict[str, Any]]:
    """The MeshCat commands embedded in an animation.html, unpacked."""
    block = page[page.index("var commands = [") :]
    return [umsgpack.unpackb(base64.b64decode(b64)) for b64 in re.findall(r'"([A-Za-z0-9+/=]{8,})"', block)]


def animation_clips(page: str) -> dict[str, dict[str, Any]]:
    (animation,) = [c for c in page_commands(page) if c["type"] == "set_animation"]
    return {entry["path"]: entry["clip"] for entry in animation["animations"]}


def track(clip: dict[str, Any], name: str) -> tuple[np.ndarray, np.ndarray]:
    (found,) = [t for t in clip["tracks"] if t["name"] == name]
    times = np.array([key["time"] for key in found["keys"]], dtype=float)
    values = np.array([key["value"] for key in found["keys"]], dtype=float)
    return times, values


def step_value(times: np.ndarray, values: np.ndarray, time: float) -> np.ndarray:
    """The value of a track at ``time`` for a track whose switches are one key apart (the last key at or before)."""
    return values[np.searchsorted(times, time + 1e-9, side="right") - 1]


@pytest.fixture(scope="module")
def world() -> StandInWorld:
    return stand_in_world()


@pytest.fixture(scope="module")
def run_log(samm_chain: vlink.Chain) -> dict[str, np.ndarray]:
    return samm_run_log(samm_chain, blocked=(0.8, 1.4))


# -- the scene -----------------------------------------------------------------------------
def test_scene_holds_every_robot_visual_the_obstacles_the_target_and_the_line_of_sight(samm_chain, world):
    scene = viz.Scene(samm_chain, world)
    window = scene.viewer.window
    assert isinstance(window, viz.RecordingWindow)
    names = [geometry.name for geometry in samm_chain.visual_model.geometryObjects]
    assert len(names) == 11
    assert scene.robot_paths() == [f"robot/visuals/{name}" for name in names]
    for path in scene.robot_paths():
        assert unpacked_object(window, f"meshcat/{path}")["object"]["type"] == "Mesh"
    assert scene.obstacle_paths() == [f"obstacles/{o.name}" for o in world.obstacles]
    for path in scene.obstacle_paths():
        assert unpacked_object(window, f"meshcat/{path}/shape")["object"]["type"] == "Mesh"
    link = samm_chain.links[0]
    target = unpacked_object(window, f"meshcat/{scene.target_path(link)}")
    assert target["object"]["type"] == "Mesh" and target["geometries"][0]["type"] == "SphereGeometry"
    los = unpacked_object(window, f"meshcat/{scene.los_path(link)}")
    assert los["object"]["type"] == "Mesh" and los["geometries"][0]["type"] == "CylinderGeometry"
    frustum = unpacked_object(window, f"meshcat/{scene.frustum_path(link)}")
    assert frustum["object"]["type"] == "LineSegments"


def test_robot_visuals_keep_their_urdf_colors(samm_chain, world):
    window = viz.Scene(samm_chain, world).viewer.window
    for geometry in samm_chain.visual_model.geometryObjects:
        color = unpacked_object(window, f"meshcat/robot/visuals/{geometry.name}")["materials"][0]["color"]
        rgb = [(color >> 16) / 255, ((color >> 8) & 255) / 255, (color & 255) / 255]
        np.testing.assert_allclose(rgb, geometry.meshColor[:3], atol=1.0 / 255, err_msg=geometry.name)


def test_obstacles_have_their_shape_pose_and_a_color(samm_chain, world):
    scene = viz.Scene(samm_chain, world)
    window = scene.viewer.window
    scene.display(samm_chain.configuration(SAMM_Q0, TARGET), [True], t=0.0)
    shapes = {}
    for obstacle, path in zip(world.obstacles, scene.obstacle_paths()):
        data = unpacked_object(window, f"meshcat/{path}/shape")
        shapes[obstacle.kind] = data["geometries"][0]
        assert data["materials"][0]["color"] != 0
        np.testing.assert_allclose(transform(window, f"meshcat/{path}"), obstacle.pose_at(0.0).homogeneous, atol=POSE_TOLERANCE)
    assert shapes["sphere"]["type"] == "SphereGeometry" and shapes["sphere"]["radius"] == pytest.approx(0.1)
    assert (shapes["box"]["width"], shapes["box"]["height"], shapes["box"]["depth"]) == pytest.approx((0.4, 0.3, 0.6))
    assert shapes["cylinder"]["height"] == pytest.approx(1.8) and shapes["cylinder"]["radiusTop"] == pytest.approx(0.08)
    # three.js cylinders lie along y: the shape is turned so that its axis is the obstacle's z.
    np.testing.assert_allclose(transform(window, "meshcat/obstacles/pole/shape")[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    assert shapes["capsule"]["height"] == pytest.approx(0.6)
    for end, z in (("end_top", 0.3), ("end_bottom", -0.3)):
        assert unpacked_object(window, f"meshcat/obstacles/bar/{end}")["geometries"][0]["type"] == "SphereGeometry"
        assert transform(window, f"meshcat/obstacles/bar/{end}")[2, 3] == pytest.approx(z)
    assert shapes["mesh"]["type"] == "BufferGeometry"  # the convex hull of the vertices
    positions = np.frombuffer(shapes["mesh"]["data"]["attributes"]["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    assert len(positions) == 8 and np.abs(positions).max() == pytest.approx(0.1)
    # The moving ball is moved, the others are not sent again.
    scene.display(samm_chain.configuration(SAMM_Q0, TARGET), [True], t=1.0)
    np.testing.assert_allclose(transform(window, "meshcat/obstacles/ball")[:3, 3], [1.2, -0.2, 1.2], atol=POSE_TOLERANCE)


def test_unknown_obstacle_kind_names_the_allowed_ones(samm_chain):
    with pytest.raises(vlink.InvalidInput, match="sphere.*box.*capsule.*cylinder.*mesh"):
        viz.Scene(samm_chain, [StandIn("cone", "c", (1.0, 0.0, 0.0))])


def test_line_of_sight_runs_from_the_camera_to_the_target(samm_chain, world):
    scene = viz.Scene(samm_chain, world)
    q = samm_chain.configuration(SAMM_Q1, TARGET)
    scene.display(q, [True], target=TARGET[None, :])
    camera = samm_chain.camera_pose(q).translation
    matrix = transform(scene.viewer.window, f"meshcat/{scene.los_path(samm_chain.links[0])}")
    axis = matrix[:3, 1]  # the unit cylinder's axis, scaled by the length
    np.testing.assert_allclose(matrix[:3, 3] - 0.5 * axis, camera, atol=POSE_TOLERANCE)
    np.testing.assert_allclose(matrix[:3, 3] + 0.5 * axis, TARGET, atol=POSE_TOLERANCE)
    np.testing.assert_allclose(transform(scene.viewer.window, "meshcat/targets/target")[:3, 3], TARGET, atol=POSE_TOLERANCE)
    np.testing.assert_allclose(transform(scene.viewer.window, "meshcat/frustums/target"), samm_chain.camera_pose(q).homogeneous, atol=POSE_TOLERANCE)


def test_live_line_of_sight_color_follows_visibility(samm_chain, world):
    scene = viz.Scene(samm_chain, world)
    window = scene.viewer.window
    path = f"meshcat/{scene.los_path(samm_chain.links[0])}"
    q = samm_chain.configuration(SAMM_Q0, TARGET)

    def colors() -> list[list[float]]:
        return [umsgpack.unpackb(p)["value"] for p in node(window, path).properties if umsgpack.unpackb(p)["property"] == "color"]

    assert unpacked_object(window, path)["materials"][0]["color"] == vlink.viz.style.hex_color(viz.VISIBLE_COLOR)
    scene.display(q, [True])
    assert scene.visible == [True] and colors() == []
    scene.display(q, [False])
    assert scene.visible == [False]
    assert colors()[-1] == pytest.approx([*viz.BLOCKED_COLOR, 1.0])
    scene.display(q, [False])
    assert len(colors()) == 1  # unchanged visibility sends nothing
    scene.display(q, np.array([True]))
    assert colors()[-1] == pytest.approx([*viz.VISIBLE_COLOR, 1.0])
    with pytest.raises(vlink.InvalidInput, match="one flag per virtual link"):
        scene.display(q, [True, False])


# -- animation.html ------------------------------------------------------------------------
def test_animation_line_of_sight_color_follows_the_log(tmp_path, samm_chain, world, run_log):
    fps = 20.0
    page = viz.write_animation(tmp_path, samm_chain, world, run_log, fps=fps).read_text()
    clips = animation_clips(page)
    times, colors = track(clips["/meshcat/lines_of_sight/target/<object>"], ".material.color")
    visible = run_log["visible"][:, 0]
    assert visible.any() and not visible.all()
    for t, flag in zip(run_log["t"], visible):
        np.testing.assert_allclose(step_value(times, colors, t * fps), viz.los_color(flag), atol=1e-6, err_msg=f"t = {t}")
    assert len(times) <= 6  # a key at each end and two per switch, not one per step


def test_animation_moves_every_moving_node_along_the_run(tmp_path, samm_chain, world, run_log):
    fps = 20.0
    page = viz.write_animation(tmp_path / "a.html", samm_chain, world, run_log, fps=fps).read_text()
    clips = animation_clips(page)
    moving = [f"/meshcat/robot/visuals/{g.name}" for g in samm_chain.visual_model.geometryObjects]
    moving += ["/meshcat/obstacles/ball", "/meshcat/targets/target", "/meshcat/lines_of_sight/target", "/meshcat/frustums/target"]
    assert set(moving) <= set(clips)
    assert "/meshcat/obstacles/pole" not in clips  # a static obstacle keeps its transform
    times, positions = track(clips["/meshcat/robot/visuals/stereo_head_0"], ".position")
    assert len(times) == pytest.approx(2.0 * fps + 1, abs=1)  # decimated from 201 steps
    model, data = samm_chain.model, samm_chain.model.createData()
    geometry_data = samm_chain.visual_model.createData()
    head = samm_chain.visual_model.getGeometryId("stereo_head_0")
    for frame, position in zip(times, positions):
        index = int(np.argmin(np.abs(run_log["t"] * fps - frame)))
        pin.forwardKinematics(model, data, run_log["q"][index])
        pin.updateGeometryPlacements(model, data, samm_chain.visual_model, geometry_data)
        np.testing.assert_allclose(position, geometry_data.oMg[head].translation, atol=POSE_TOLERANCE)
    _, scales = track(clips["/meshcat/lines_of_sight/target"], ".scale")
    assert np.all(scales[:, 1] > 1.0) and np.allclose(scales[:, [0, 2]], 1.0)
    assert animation_options(page) == {"play": True, "repetitions": float("inf")}  # looping


def animation_options(page: str) -> dict[str, Any]:
    (animation,) = [c for c in page_commands(page) if c["type"] == "set_animation"]
    return animation["options"]


class _ExternalReferences(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.references: list[tuple[str, str, str]] = []
        self.scripts = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.scripts += tag == "script"
        for name, value in attrs:
            if name in ("src", "href", "data", "action") and value:
                self.references.append((tag, name, value))


def test_animation_html_is_one_self_contained_file(tmp_path, samm_chain, world, run_log):
    path = viz.write_animation(tmp_path, samm_chain, world, run_log)
    assert path == tmp_path / "animation.html"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["animation.html"]
    page = path.read_text()
    parser = _ExternalReferences()
    parser.feed(page)
    assert parser.references == []  # no script, stylesheet, image or frame loaded from elsewhere
    assert parser.scripts == 2  # MeshCat's viewer (three.js inside) and the scene
    assert "MeshCat" in page and "WebGLRenderer" in page  # the viewer and three.js are inline
    assert "fetch(" not in page[page.index("var viewer = new MeshCat.Viewer") :]  # commands decoded in place


def test_twenty_second_samm_animation_stays_small(tmp_path, samm_chain, world):
    log = samm_run_log(samm_chain, duration=20.0, dt=0.01, blocked=(8.0, 12.0))
    path = viz.write_animation(tmp_path, samm_chain, world, log)
    assert path.stat().st_size < MAX_ANIMATION_BYTES


def test_writing_an_animation_starts_no_process(tmp_path, samm_chain, world, run_log, monkeypatch):
    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("write_animation must not start a process (no server without --viz)")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    viz.write_animation(tmp_path, samm_chain, world, run_log)


def test_a_log_without_a_key_is_an_error_that_names_it(tmp_path, samm_chain, run_log):
    log = dict(run_log)
    del log["visible"]
    with pytest.raises(vlink.InvalidInput, match="visible"):
        viz.write_animation(tmp_path, samm_chain, None, log)
    with pytest.raises(vlink.InvalidInput, match="log\\['q'\\]"):
        viz.write_animation(tmp_path, samm_chain, None, {**run_log, "q": run_log["q"][:, :9]})


def test_an_npz_log_works_like_a_dict(tmp_path, samm_chain, world, run_log):
    np.savez(tmp_path / "log.npz", **run_log)
    with np.load(tmp_path / "log.npz") as log:
        path = viz.write_animation(tmp_path / "from_npz.html", samm_chain, world, log)
    assert path.stat().st_size > 0


def test_import_vlink_does_not_import_meshcat():
    code = "import sys, vlink; print('meshcat' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"
    assert vlink.write_animation is viz.write_animation and vlink.LiveViewer is viz.LiveViewer  # lazy names
    package = Path(vlink.__file__).parent
    sources = package.rglob("*.py")
    importers = [p.relative_to(package) for p in sources if re.search(r"^\s*(import|from)\s+meshcat", p.read_text(), re.M)]
    assert importers and all(p.parts[0] == "viz" for p in importers)  # vlink.viz alone imports MeshCat


# -- the live server -----------------------------------------------------------------------
def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of the TCP sockets that process ``pid`` listens on (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            target = os.readlink(fd)
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    sockets = []
    for table, size in (("tcp", 4), ("tcp6", 16)):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != "0A" or inode not in inodes:  # 0A: LISTEN
                continue
            address, port = local.split(":")
            raw = bytes.fromhex(address)
            if size == 4:
                text = ".".join(str(b) for b in raw[::-1])
            else:
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                text = ipaddress.IPv6Address(b"".join(words)).compressed
            sockets.append((text, int(port, 16)))
    return sockets


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie waiting for its parent does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_gone(pid: int, timeout: float = PROCESS_GONE_TIMEOUT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return not alive(pid)


def test_live_server_listens_on_loopback_only_and_is_gone_after_close(samm_chain, world, capsys):
    with viz.LiveViewer(samm_chain, world) as live:
        pid = live.server_pid
        assert pid is not None and alive(pid)
        sockets = listening_sockets(pid)
        web_port = int(re.match(r"http://127\.0\.0\.1:(\d+)/static/", live.url).group(1))
        zmq_port = int(re.match(r"tcp://127\.0\.0\.1:(\d+)$", live.zmq_url).group(1))
        assert {port for _, port in sockets} == {web_port, zmq_port}
        assert {address for address, _ in sockets} == {"127.0.0.1"}, sockets
        live.update(samm_chain.configuration(SAMM_Q1, TARGET), [False], t=0.5)
        assert live.scene.visible == [False]
        record = {"t": 0.6, "q": samm_chain.configuration(SAMM_Q0, TARGET), "visible": np.array([True]), "target": TARGET[None, :]}
        live.on_step(60, record)  # the hook of Simulation.run(on_step=...)
        assert live.scene.visible == [True]
    assert f"vlink: MeshCat viewer at {live.url}" in capsys.readouterr().out
    assert live.closed and wait_gone(pid)
    with pytest.raises(viz.ViewerError, match="closed"):
        live.update(samm_chain.configuration(SAMM_Q1, TARGET), [True])
    live.close()  # idempotent


def test_live_viewer_connects_to_a_running_server_and_leaves_it_running(samm_chain):
    with viz.LiveViewer(samm_chain, print_url=False) as owner:
        with viz.LiveViewer(samm_chain, zmq_url=owner.zmq_url, print_url=False) as guest:
            assert guest.server_pid is None and guest.url == owner.url
            guest.update(samm_chain.configuration(SAMM_Q1, TARGET), [True])
        assert alive(owner.server_pid)
    assert wait_gone(owner.server_pid)


def test_no_server_answering_is_a_viewer_error(samm_chain, monkeypatch):
    with pytest.raises(viz.ViewerError, match="no MeshCat server answered"):
        viz.LiveViewer(samm_chain, zmq_url="tcp://127.0.0.1:1", print_url=False, timeout=0.3)
    assert not vlink.viz.server.OPEN_VIEWERS


_CHILD = textwrap.dedent(
    """
    import sys, time, vlink
    from vlink import viz
    chain = vlink.attach_virtual_link(vlink.load_robot("samm"), "camera", kind="spatial")
    live = viz.LiveViewer(chain, print_url=False)
    print(live.server_pid, flush=True)
    sys.stdin.readline()  # the test checks the server, then lets us go on
    if sys.argv[1] == "exit":
        sys.exit(0)  # no close(): atexit stops the server
    time.sleep(60)
    """
)


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "SIGKILL", "exit"])
def test_server_does_not_outlive_vlink(how):
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, how], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        line = child.stdout.readline()
        assert line.strip().isdigit(), child.stderr.read()
        server = int(line)
        assert alive(server)
        child.stdin.write("go\n")
        child.stdin.flush()
        time.sleep(0.2)  # the child is back in time.sleep (or exiting)
        if how != "exit":
            child.send_signal(getattr(signal, how))
        child.wait(10)
        # SIGKILL leaves no time to clean up: the server sees its parent gone and exits.
        assert wait_gone(server), f"the MeshCat server {server} survived {how} of vlink"
        if how == "SIGTERM":
            assert child.returncode == -signal.SIGTERM
        if how == "SIGINT":
            assert "KeyboardInterrupt" in child.stderr.read()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


def test_signal_handlers_are_restored_after_close(samm_chain):
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with viz.LiveViewer(samm_chain, print_url=False):
        assert signal.getsignal(signal.SIGTERM) is vlink.viz.server.on_signal
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


@pytest.mark.skipif(not hasattr(vlink, "World"), reason="vlink.geometry.obstacles has not landed yet: the stand-ins above cover the attributes")
def test_scene_draws_the_real_obstacles(samm_chain):
    cube = [[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)]
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    world = vlink.World([
        vlink.Sphere(0.1, position=(1.0, 0.2, 1.0)),
        vlink.Cylinder(0.1, 1.5, position=(1.2, 0.3, 0.75), name="pole"),
        vlink.Box((0.2, 0.3, 0.4), position=(1.5, -0.4, 0.2), rpy=(0.0, 0.0, 0.5)),
        vlink.Capsule(0.05, 0.5, position=(1.4, 0.6, 1.0), velocity=(0.0, -0.1, 0.0)),
        vlink.ConvexMesh(cube, position=(1.8, 0.9, 0.4)),
        vlink.ConvexMesh(cube, faces=quads, position=(1.8, -0.9, 0.4)),
    ])
    scene = viz.Scene(samm_chain, world)
    assert len(set(scene.obstacle_paths())) == 6 and "obstacles/pole" in scene.obstacle_paths()
    scene.display(samm_chain.configuration(SAMM_Q0, TARGET), [True], t=2.0)
    for obstacle, path in zip(world.obstacles, scene.obstacle_paths()):
        assert unpacked_object(scene.viewer.window, f"meshcat/{path}/shape")["object"]["type"] == "Mesh"
        np.testing.assert_allclose(transform(scene.viewer.window, f"meshcat/{path}"), obstacle.pose_at(2.0).homogeneous, atol=POSE_TOLERANCE)


def test_an_appearing_obstacle_is_hidden_until_it_appears(tmp_path, samm_chain, world, run_log):
    """A scenario obstacle with ``appear_time`` is absent before it for the camera and the
    controller (vlink.sim.faults); the viewer hides it until then, live and in animation.html."""
    count = len(world.obstacles)
    appear = [None] * count
    appear[0] = 0.9  # [s]
    fps = 20.0
    page = viz.write_animation(tmp_path, samm_chain, world, run_log, fps=fps, appear_times=appear).read_text()
    clips = animation_clips(page)
    path = f"/meshcat/{viz.Scene(samm_chain, world).obstacle_paths()[0]}"
    times, shown = track(clips[path], ".visible")
    assert step_value(times, shown, 0.0) == 0.0
    assert step_value(times, shown, (0.9 - run_log["t"][0]) * fps - 1.0) == 0.0
    assert step_value(times, shown, (0.9 - run_log["t"][0]) * fps) == 1.0
    for other in viz.Scene(samm_chain, world).obstacle_paths()[1:]:
        assert not any(t["name"] == ".visible" for t in clips.get(f"/meshcat/{other}", {"tracks": []})["tracks"])

    scene = viz.Scene(samm_chain, world, appear_times=appear)
    window = scene.viewer.window
    q = samm_chain.configuration(SAMM_Q0, TARGET)

    def visibility() -> list[bool]:
        props = [umsgpack.unpackb(p) for p in node(window, f"meshcat/{scene.obstacle_paths()[0]}").properties]
        return [p["value"] for p in props if p["property"] == "visible"]

    scene.display(q, [True], t=0.0)
    assert visibility() == [False]
    scene.display(q, [True], t=0.5)
    assert visibility() == [False]  # unchanged: nothing sent
    scene.display(q, [True], t=1.0)
    assert visibility() == [False, True]
    with pytest.raises(vlink.InvalidInput, match="appear_times"):
        viz.Scene(samm_chain, world, appear_times=[1.0] * (count + 1))


# -- the opening view and the clock (issue 17, item 8) ---------------------------------------
def test_the_animation_shows_one_time_label_at_a_time(tmp_path, samm_chain, world, run_log):
    fps = 20.0
    page = viz.write_animation(tmp_path, samm_chain, world, run_log, fps=fps).read_text()
    clips = animation_clips(page)
    labels = sorted((path for path in clips if path.startswith("/meshcat/clock/")), key=lambda p: int(p.rsplit("/", 1)[1]))
    duration = float(run_log["t"][-1] - run_log["t"][0])
    assert len(labels) == int(np.floor(duration)) + 1  # one per simulated second: t = 0 s, 1 s, ...
    for time_s in np.arange(0.0, duration, 0.05):
        shown = [int(path.rsplit("/", 1)[1]) for path in labels if step_value(*track(clips[path], ".visible"), time_s * fps)]
        assert shown == [int(np.floor(time_s + 1e-9))], f"t = {time_s:.2f} s"


def test_the_opening_view_looks_square_at_the_first_line_of_sight(samm_chain, world):
    """From the side of the camera-to-target line, so what stands between them is in view."""
    scene = viz.Scene(samm_chain, world)
    for target in (np.array([3.0, 0.2, 1.1]), np.array([0.6, 3.0, 1.1])):
        q = samm_chain.configuration(SAMM_Q0, target)
        scene.frame_view(q, [target])
        _, offset, _ = scene.view
        camera = samm_chain.camera_pose(q, "target").translation
        along = (target - camera)[:2] / np.linalg.norm((target - camera)[:2])
        level = offset[:2] / np.linalg.norm(offset[:2])
        assert abs(level @ along) < 0.2  # nearly square to the line of sight (0.15 along it, towards the target)
        assert offset[2] > 0.0  # from above
