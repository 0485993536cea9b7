"""MeshCat in a real headless browser: Debian's chromium driven by Playwright.

CI installs ``chromium`` (``.ci/run``) and the ``playwright`` Python package (the
``test`` extra); the browser is never downloaded (no ``playwright install``). These
tests are skipped, with the reason, only when one of the two is missing.

What they show: the static ``animation.html`` of a short samm run opens from
``file://`` with no network, every visual of the robot is in the three.js scene, the
canvas is not blank and two instants of the animation differ; against the live
server, the page shows the robot and an update from Python changes the picture. A
session fixture checks that no chromium or MeshCat process survives the session.
"""

from __future__ import annotations

import io
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink import viz

from test_viz import SAMM_Q0, SAMM_Q1, TARGET, alive, samm_run_log, stand_in_world, wait_gone

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"{CHROMIUM} is missing (CI installs it: apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="the playwright Python package is missing (pip install -e '.[test]')"
)
Image = pytest.importorskip("PIL.Image", reason="Pillow (a meshcat dependency) is missing")

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 640, "height": 480}
LOAD_TIMEOUT_MS = 20_000
CHANGE_TIMEOUT_MS = 10_000
# A pixel "differs" when one of its channels moves by more than this (out of 255).
PIXEL_TOLERANCE = 12
# Material colors travel as 8-bit hex (set_object) or floats (set_property).
COLOR_TOLERANCE = 2.0 / 255.0
# Fractions of the canvas's pixels: the drawn scene vs. the empty background, two instants.
MIN_SCENE_FRACTION = 0.02
MIN_CHANGE_FRACTION = 0.002
SCREENSHOTS = Path(os.environ.get("VLINK_SCREENSHOTS", "")) if os.environ.get("VLINK_SCREENSHOTS") else None


# -- processes --------------------------------------------------------------------------
def descendants(pid: int) -> list[int]:
    """Every live process under ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if fields[0] != "Z":
                children.setdefault(int(fields[1]), []).append(int(entry.name))
    found, stack = [], [pid]
    while stack:
        for child in children.get(stack.pop(), []):
            found.append(child)
            stack.append(child)
    return found


def command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def is_viewer_process(pid: int) -> bool:
    line = command_line(pid)
    return "chromium" in line or "vlink.viz" in line or "meshcat" in line or "playwright" in line


@pytest.fixture(scope="session")
def no_leftover_processes():
    """At the end of the session: no chromium, Playwright driver or MeshCat server of ours is left."""
    seen: set[int] = set()
    yield seen
    survivors = []
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        survivors = [pid for pid in set(descendants(os.getpid())) | seen if alive(pid) and is_viewer_process(pid)]
        if not survivors:
            break
        time.sleep(0.1)
    for pid in survivors:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not survivors, "processes survived the session: " + "; ".join(f"{p}: {command_line(p)}" for p in survivors)


@pytest.fixture(scope="session")
def browser(no_leftover_processes):
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        no_leftover_processes.update(pid for pid in descendants(os.getpid()) if is_viewer_process(pid))
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture()
def page_errors() -> list[str]:
    return []


@pytest.fixture()
def page(browser, page_errors):
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    page.on("pageerror", lambda error: page_errors.append(str(error)))
    try:
        yield page
    finally:
        context.close()


@pytest.fixture(scope="module")
def chain() -> vlink.Chain:
    return vlink.attach_virtual_link(vlink.load_robot("samm"), "camera", kind="spatial", fov=(60.0, 45.0), depth_range=(0.3, 4.0))


# -- the page ---------------------------------------------------------------------------
_ROBOT_IS_DRAWN = """
(paths) => {
  if (!window.viewer || !viewer.scene) return false;
  const find = (path) => {
    let object = viewer.scene;
    for (const name of path.split("/")) {
      object = object.children.find((child) => child.name === name);
      if (!object) return null;
    }
    return object;
  };
  return paths.every((path) => {
    const group = find(path);
    let meshes = 0;
    if (group) group.traverse((o) => { if (o.isMesh && o.geometry) meshes += 1; });
    return meshes > 0;
  });
}
"""

_LOS_COLOR = """
() => {
  const group = viewer.scene.getObjectByName("lines_of_sight").getObjectByName("target");
  let color = null;
  group.traverse((o) => { if (o.isMesh) color = o.material.color.toArray(); });
  return color;
}
"""


def robot_paths(chain: vlink.Chain) -> list[str]:
    return [f"meshcat/robot/visuals/{g.name}" for g in chain.visual_model.geometryObjects]


def wait_for_robot(page, chain: vlink.Chain) -> None:
    page.wait_for_function(_ROBOT_IS_DRAWN, arg=robot_paths(chain), timeout=LOAD_TIMEOUT_MS)
    # The page's scene is in; let two frames be drawn.
    page.evaluate("() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")


def screenshot(page, name: str) -> np.ndarray:
    png = page.locator("canvas").first.screenshot()
    if SCREENSHOTS is not None:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        (SCREENSHOTS / f"{name}.png").write_bytes(png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a - b).max(axis=2) > PIXEL_TOLERANCE))


def set_scene_visible(page, visible: bool) -> None:
    page.evaluate(
        "(visible) => { viewer.scene.getObjectByName('meshcat').visible = visible; viewer.set_dirty(); }", visible
    )
    page.evaluate("() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")


def seek(page, time_s: float) -> None:
    page.evaluate("(t) => { viewer.animator.pause(); viewer.animator.seek(t); }", time_s)
    page.evaluate("() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")


def wait_for_los_color(page, rgb, timeout_ms: float) -> None:
    """Wait until the page draws the line of sight in ``rgb``."""
    deadline = time.monotonic() + timeout_ms / 1000.0
    color = None
    while time.monotonic() < deadline:
        color = page.evaluate(_LOS_COLOR)
        if color is not None and np.allclose(color, rgb, atol=COLOR_TOLERANCE):
            page.evaluate("() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")
            return
        time.sleep(0.05)
    raise AssertionError(f"the line of sight is drawn in {color}, not {list(rgb)}, after {timeout_ms} ms")


def green_red_pixels(image: np.ndarray) -> tuple[int, int]:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    green = int(np.sum((g > 120) & (g > r + 60) & (g > b + 40)))
    red = int(np.sum((r > 150) & (r > g + 80) & (r > b + 80)))
    return green, red


# -- the tests --------------------------------------------------------------------------
def test_static_animation_plays_from_file_in_chromium(page, page_errors, chain, tmp_path):
    log = samm_run_log(chain, duration=2.0, dt=0.01, blocked=(1.0, np.inf))
    path = viz.write_animation(tmp_path / "animation.html", chain, stand_in_world(), log, fps=25.0)
    requests: list[str] = []

    def only_this_file(route) -> None:
        url = route.request.url
        if url.startswith(("file://", "data:", "blob:")):
            route.continue_()
        else:  # a page that needs the network is not self-contained
            requests.append(url)
            route.abort()

    page.route("**/*", only_this_file)
    page.goto(path.as_uri())
    wait_for_robot(page, chain)
    assert page.evaluate("() => window.vlink_commands_done") > 0
    assert page.evaluate("() => viewer.animator.duration") == pytest.approx(2.0, abs=0.05)

    seek(page, 0.2)
    early = screenshot(page, "static_t0.2")
    assert page.evaluate(_LOS_COLOR) == pytest.approx(list(viz.VISIBLE_COLOR), abs=COLOR_TOLERANCE)
    set_scene_visible(page, False)
    background = screenshot(page, "static_background")
    set_scene_visible(page, True)
    seek(page, 1.8)
    late = screenshot(page, "static_t1.8")
    assert page.evaluate(_LOS_COLOR) == pytest.approx(list(viz.BLOCKED_COLOR), abs=COLOR_TOLERANCE)

    assert changed_fraction(early, background) > MIN_SCENE_FRACTION, "the canvas shows nothing but the background"
    assert changed_fraction(early, late) > MIN_CHANGE_FRACTION, "two instants of the animation look the same"
    green_early, red_early = green_red_pixels(early)
    green_late, red_late = green_red_pixels(late)
    assert green_early > red_early and red_late > green_late  # the line of sight, drawn green then red
    assert requests == [] and page_errors == []


def test_live_server_shows_the_robot_and_follows_updates(page, page_errors, chain, no_leftover_processes):
    world = stand_in_world()
    with viz.LiveViewer(chain, world, print_url=False) as live:
        no_leftover_processes.add(live.server_pid)
        q0 = chain.configuration(SAMM_Q0, TARGET)
        live.update(q0, [True], t=0.0)
        page.goto(live.url)
        wait_for_robot(page, chain)
        wait_for_los_color(page, viz.VISIBLE_COLOR, LOAD_TIMEOUT_MS)
        before = screenshot(page, "live_before")
        set_scene_visible(page, False)
        background = screenshot(page, "live_background")
        set_scene_visible(page, True)
        assert changed_fraction(before, background) > MIN_SCENE_FRACTION, "the live page shows nothing but the background"

        head = "() => viewer.scene.getObjectByName('stereo_head_0').position.toArray()"
        head_before = page.evaluate(head)
        live.update(chain.configuration(SAMM_Q1, TARGET), [False], t=1.0)
        wait_for_los_color(page, viz.BLOCKED_COLOR, CHANGE_TIMEOUT_MS)
        after = screenshot(page, "live_after")
        assert np.linalg.norm(np.subtract(page.evaluate(head), head_before)) > 0.1
        assert changed_fraction(before, after) > MIN_CHANGE_FRACTION, "an update from Python did not change the picture"
        assert page_errors == []
        server = live.server_pid
    assert wait_gone(server)


_CLOCK_SHOWN = """
() => {
  const clock = viewer.scene.getObjectByName("meshcat").getObjectByName("clock");
  return clock.children.filter((label) => label.visible).map((label) => label.name);
}
"""


def test_the_animation_shows_the_simulated_time(page, page_errors, chain, tmp_path):
    """One time label at a time, the one of the current second, as three.js plays the boolean tracks."""
    log = samm_run_log(chain, duration=2.5, dt=0.01, blocked=(1.0, np.inf))
    path = viz.write_animation(tmp_path / "animation.html", chain, stand_in_world(), log, fps=25.0)
    page.goto(path.as_uri())
    wait_for_robot(page, chain)
    for time_s, label in ((0.2, "0"), (1.3, "1"), (2.4, "2")):
        seek(page, time_s)
        assert page.evaluate(_CLOCK_SHOWN) == [label], f"t = {time_s} s"
        screenshot(page, f"clock_t{time_s}")
    assert page_errors == []
