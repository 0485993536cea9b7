r"""Plots of a run, as PNG files (matplotlib, Agg canvas: no window, no pyplot state).

From a run's log (the arrays of ``log.npz``, see :data:`vlink.app.metrics.LOG_KEYS`)
and its scenario (for the robot's kinematics and the obstacles):

- ``range_angles.png``: range and bearing angles against time (true and measured),
  the goal range, the steps without a measurement shaded;
- ``clearance.png``: line-of-sight and robot clearance against time, the occlusion
  intervals shaded;
- ``joints.png``: the robot's joint trajectories and velocity commands;
- ``topdown.png``: the top-down view of one run (as one column of Fig. 2).

:func:`plot_fig2` draws the paper's Fig. 2 from two runs side by side: in the x-y
plane, the base's path, the camera's path, the line of sight at a few instants
(green: seen, red: occluded, grey: not seen for another reason), the obstacles as
circles and rectangles, and below each the line-of-sight clearance against time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from vlink.app.metrics import NO_OBSTACLE
from vlink.outputs import atomic_open
from vlink.scenario.config import Scenario
from vlink.scenario.parsers import cached_robot

# At most this many samples per curve (long runs are thinned for drawing only).
MAX_POINTS = 4000
# Number of instants at which Fig. 2 draws the line of sight.
LINE_OF_SIGHT_INSTANTS = 7
# Frames tried, in order, as "the base" of the top-down view.
BASE_FRAMES = ("base_link", "mobile_base", "base", "base_footprint")

COLORS = {"seen": "#2a9d3f", "occluded": "#d62828", "unseen": "#8d99ae", "obstacle": "#6c757d",
          "camera": "#1d4e89", "base": "#f4a261", "target": "#7b2cbf"}


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as handle:
        figure.savefig(handle, format="png", dpi=110)
    return path


def _thin(steps: int) -> np.ndarray:
    return np.unique(np.linspace(0, steps - 1, min(steps, MAX_POINTS)).astype(int)) if steps else np.zeros(0, int)


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in ``mask`` as (first, last + 1) index pairs."""
    mask = np.asarray(mask, dtype=bool).ravel()
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _shade(axes: Any, t: np.ndarray, mask: np.ndarray, color: str, label: str) -> None:
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for i, (start, stop) in enumerate(_intervals(mask)):
        axes.axvspan(t[start], t[stop - 1] + dt, color=color, alpha=0.18, lw=0, label=label if i == 0 else None)


def _link0(log: Mapping[str, Any]) -> tuple[int, int]:
    sizes = np.asarray(log["link_sizes"], dtype=int).ravel()
    return 0, int(sizes[0])


def _coordinate_names(size: int) -> tuple[str, ...]:
    return ("theta", "range") if size == 2 else ("pan", "tilt", "range")


def _column(log: Mapping[str, Any], key: str) -> np.ndarray:
    array = np.asarray(log[key])
    return array.reshape(array.shape[0], -1)


def plot_range_angles(log: Mapping[str, Any], path: str | Path, range_goal: float | None = None,
                      title: str = "") -> Path:
    """Range and bearing angles of link 0 against time."""
    t = np.asarray(log["t"], dtype=float)
    start, size = _link0(log)
    s_true = _column(log, "s_true")[:, start:start + size]
    s_measured = _column(log, "s_measured")[:, start:start + size]
    measured = _column(log, "measured")[:, 0].astype(bool)
    index = _thin(t.size)
    names = _coordinate_names(size)
    figure = Figure(figsize=(9, 6), layout="constrained")
    range_axes, angle_axes = figure.subplots(2, 1, sharex=True)
    range_axes.plot(t[index], s_true[index, -1], color="black", label="range (true)")
    shown = index[measured[index]]
    range_axes.plot(t[shown], s_measured[shown, -1], ".", ms=2, color=COLORS["camera"], label="range (measured)")
    if range_goal is not None:
        range_axes.axhline(range_goal, ls="--", color="grey", label=f"goal {range_goal:g} m")
    range_axes.set_ylabel("range [m]")
    for axes in (range_axes, angle_axes):
        _shade(axes, t, ~measured, COLORS["unseen"], "no measurement")
    for k, name in enumerate(names[:-1]):
        line, = angle_axes.plot(t[index], np.rad2deg(s_true[index, k]), label=f"{name} (true)")
        angle_axes.plot(t[shown], np.rad2deg(s_measured[shown, k]), ".", ms=2, color=line.get_color())
    angle_axes.axhline(0.0, color="grey", lw=0.8)
    angle_axes.set_ylabel("angle [deg]")
    angle_axes.set_xlabel("time [s]")
    for axes in (range_axes, angle_axes):
        axes.grid(alpha=0.3)
        axes.legend(loc="best", fontsize=8)
    figure.suptitle(title or "Range and bearing of the target")
    return _save(figure, Path(path))


def plot_clearance(log: Mapping[str, Any], path: str | Path, title: str = "") -> Path:
    """Line-of-sight (and robot) clearance against time, occlusion intervals shaded."""
    t = np.asarray(log["t"], dtype=float)
    index = _thin(t.size)
    los = _column(log, "los_clearance").astype(float)
    occluded = _column(log, "occluded").astype(bool)
    robot = np.asarray(log["robot_clearance"], dtype=float).ravel()
    figure = Figure(figsize=(9, 4), layout="constrained")
    axes = figure.subplots()
    for link in range(los.shape[1]):
        values = np.where(los[index, link] >= NO_OBSTACLE, np.nan, los[index, link])
        axes.plot(t[index], values, label="line of sight" + (f" (link {link})" if los.shape[1] > 1 else ""))
    if np.any(robot < NO_OBSTACLE):
        axes.plot(t[index], np.where(robot[index] >= NO_OBSTACLE, np.nan, robot[index]), color=COLORS["base"],
                  label="robot")
    axes.axhline(0.0, color="black", lw=0.8)
    _shade(axes, t, np.any(occluded, axis=1), COLORS["occluded"], "occluded")
    axes.set_xlabel("time [s]")
    axes.set_ylabel("clearance [m]")
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize=8)
    figure.suptitle(title or "Clearance (<= 0: blocked / in contact)")
    return _save(figure, Path(path))


def plot_joints(log: Mapping[str, Any], path: str | Path, joint_names: Sequence[str] | None = None,
                title: str = "", limits: tuple[Any, Any] | None = None,
                units: Sequence[str] | None = None) -> Path:
    """One small panel per joint coordinate: its position against time, the region
    outside its limits shaded, and its velocity command (grey, right axis).

    Args:
        log: The run's log (``t``, ``q_robot``, optionally ``command``).
        path: The PNG to write.
        joint_names: One label per coordinate of ``q_robot``.
        title: The figure's title.
        limits: ``(lower, upper)`` position limits per coordinate (infinite: none shown).
        units: Per coordinate ``"rad"``, ``"m"`` or ``""`` (a cos/sin pair of a continuous joint).
    """
    t = np.asarray(log["t"], dtype=float)
    index = _thin(t.size)
    q = _column(log, "q_robot").astype(float)
    command = _column(log, "command").astype(float) if "command" in log else None
    count = q.shape[1]
    names = list(joint_names) if joint_names is not None and len(joint_names) == count else \
        [f"q[{i}]" for i in range(count)]
    unit_of = list(units) if units is not None and len(units) == count else ["rad or m"] * count
    columns = min(3, max(1, count))
    rows = int(math.ceil(count / columns))
    figure = Figure(figsize=(3.4 * columns, 1.9 * rows + 0.6), layout="constrained")
    axes = figure.subplots(rows, columns, sharex=True, squeeze=False).ravel()
    lower = np.asarray(limits[0], dtype=float) if limits is not None else np.full(count, -np.inf)
    upper = np.asarray(limits[1], dtype=float) if limits is not None else np.full(count, np.inf)
    for i in range(count):
        ax = axes[i]
        ax.plot(t[index], q[index, i], lw=1.2, color="C0")
        # Zoomed on the motion (a limit far away would flatten it), with a limit drawn
        # when the motion comes near it: the shaded band is what lies beyond it.
        finite = q[np.isfinite(q[:, i]), i]
        if finite.size:
            least, most = float(finite.min()), float(finite.max())
            pad = max(0.25 * (most - least), 0.05)
            low, high = least - pad, most + pad
            if np.isfinite(lower[i]) and lower[i] > low - pad:
                low = min(low, lower[i] - pad)
                ax.axhspan(low, lower[i], color="C3", alpha=0.15, lw=0)
            if np.isfinite(upper[i]) and upper[i] < high + pad:
                high = max(high, upper[i] + pad)
                ax.axhspan(upper[i], high, color="C3", alpha=0.15, lw=0)
            ax.set_ylim(low, high)
        unit = unit_of[i]
        ax.set_title(f"{names[i]}" + (f" [{unit}]" if unit else ""), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if command is not None and i < command.shape[1] and command.shape[1] == count:
            twin = ax.twinx()
            twin.plot(t[index], command[index, i], lw=0.7, color="0.55")
            twin.tick_params(labelsize=6, colors="0.45")
    for ax in axes[count:]:
        ax.set_visible(False)
    for ax in axes[max(0, count - columns):count]:
        ax.set_xlabel("time [s]", fontsize=8)
    figure.suptitle((title or "Joint trajectories") + "  (blue: position; grey, right axis: velocity command "
                    "per second; shaded, when near: beyond the limits)", fontsize=9)
    return _save(figure, Path(path))


# -- the top-down view (Fig. 2) ----------------------------------------------------------


def _rotation(rpy: Sequence[float]) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*map(float, rpy))


def _turn(o: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """z of (a - o) x (b - o): > 0 for a counter-clockwise turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (monotone chain), counter-clockwise."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(sequence: list) -> list:
        out: list = []
        for p in sequence:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def obstacle_outline(obstacle: Mapping[str, Any], t: float = 0.0) -> np.ndarray:
    """The obstacle's outline projected on the x-y plane at time ``t`` [s], as polygon points."""
    position = np.asarray(obstacle.get("position", (0.0, 0.0, 0.0)), dtype=float)
    position = position + t * np.asarray(obstacle.get("velocity", (0.0, 0.0, 0.0)), dtype=float)
    rotation = _rotation(obstacle.get("rpy", (0.0, 0.0, 0.0)))
    circle = np.stack([np.cos(a := np.linspace(0, 2 * np.pi, 48, endpoint=False)), np.sin(a)], axis=1)
    shape = obstacle["shape"]
    if shape == "box":
        half = 0.5 * np.asarray(obstacle["size"], dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        return _hull((corners @ rotation.T + position)[:, :2])
    radius = float(obstacle["radius"])
    if shape == "sphere":
        return position[:2] + radius * circle
    half_length = 0.5 * float(obstacle["length"])
    axis = rotation[:, 2]
    ends = [position - half_length * axis, position + half_length * axis]
    points = np.concatenate([end[:2] + radius * circle for end in ends])
    return _hull(points)


def _base_frame(robot: Any) -> int | None:
    for name in BASE_FRAMES:
        if name in robot.frames:
            return robot.frame_id(name)
    return None


def _kinematics(log: Mapping[str, Any], scenario: Scenario | None, index: np.ndarray
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Camera and base positions [m] at the steps ``index`` (None without a scenario)."""
    if scenario is None or "q_robot" not in log:
        return None, None
    robot = cached_robot(scenario.robot.model, scenario.robot.mobile_base)
    model, data = robot.model, robot.model.createData()
    camera_id, base_id = robot.frame_id(scenario.robot.camera), _base_frame(robot)
    q = _column(log, "q_robot").astype(float)
    camera, base = np.zeros((index.size, 3)), np.zeros((index.size, 3))
    for row, k in enumerate(index):
        pin.framesForwardKinematics(model, data, q[k])
        camera[row] = data.oMf[camera_id].translation
        base[row] = data.oMf[base_id].translation if base_id is not None else data.oMi[1].translation
    return camera, base


def _draw_topdown(axes: Any, log: Mapping[str, Any], scenario: Scenario | None, title: str) -> None:
    t = np.asarray(log["t"], dtype=float)
    index = _thin(t.size)
    target = np.asarray(log["target"], dtype=float)
    target = target.reshape(target.shape[0], -1, target.shape[-1])[:, 0, :]
    visible = _column(log, "visible")[:, 0].astype(bool)
    occluded = _column(log, "occluded")[:, 0].astype(bool)
    camera, base = _kinematics(log, scenario, index)
    if scenario is not None:
        for obstacle in scenario.obstacles:
            outline = obstacle_outline(obstacle, 0.0)
            axes.add_patch(Polygon(outline, closed=True, color=COLORS["obstacle"], alpha=0.7))
            if any(obstacle.get("velocity", (0.0, 0.0, 0.0))) and t.size:
                axes.add_patch(Polygon(obstacle_outline(obstacle, float(t[-1] - t[0])), closed=True, fill=False,
                                       ls="--", color=COLORS["obstacle"]))
            right = outline[np.argmax(outline[:, 0])]
            axes.annotate(obstacle.get("name", ""), right, textcoords="offset points", xytext=(3, -3), fontsize=7,
                          color=COLORS["obstacle"])
    axes.plot(target[index, 0], target[index, 1], color=COLORS["target"], lw=1.5, label="target")
    if camera is not None and base is not None:
        axes.plot(base[:, 0], base[:, 1], color=COLORS["base"], lw=2.0, label="base (start o, end >)")
        axes.plot(*base[0, :2], "o", ms=5, color=COLORS["base"])
        _arrow_at_end(axes, base, COLORS["base"])
        axes.plot(camera[:, 0], camera[:, 1], color=COLORS["camera"], lw=1.5, label="camera (end >)")
        _arrow_at_end(axes, camera, COLORS["camera"])
        instants = np.unique(np.linspace(0, index.size - 1, LINE_OF_SIGHT_INSTANTS).astype(int))
        occurred: set[str] = set()
        for row in instants:
            k = index[row]
            kind = "seen" if visible[k] else "occluded" if occluded[k] else "unseen"
            occurred.add(kind)
            axes.plot([camera[row, 0], target[k, 0]], [camera[row, 1], target[k, 1]], color=COLORS[kind], lw=1.0)
            axes.plot(*camera[row, :2], "o", ms=3, color=COLORS["camera"])
            axes.plot(*target[k, :2], "o", ms=3, color=COLORS["target"])
            # Time labels beside the target's path, on a white ground, off the lines of sight.
            axes.annotate(f"{t[k]:.1f} s", target[k, :2], textcoords="offset points", xytext=(8, -3), fontsize=7,
                          bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
        # The legend lists only what occurred at the drawn instants.
        for name, kind in (("line of sight: seen", "seen"), ("line of sight: occluded", "occluded"),
                           ("line of sight: not seen", "unseen")):
            if kind in occurred:
                axes.plot([], [], color=COLORS[kind], label=name)
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize=7)
    seen = 100.0 * float(np.mean(visible)) if visible.size else 0.0
    axes.set_title(f"{title}\nseen {seen:.0f} % of steps, occluded {int(np.count_nonzero(occluded))} steps",
                   fontsize=10)


def _arrow_at_end(axes: Any, path: np.ndarray, color: str) -> None:
    """An arrowhead on the last segment of ``path`` that moved: which way it went."""
    moves = np.flatnonzero(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1) > 1e-6)
    if moves.size:
        k = int(moves[-1])
        axes.annotate("", xy=path[k + 1, :2], xytext=path[k, :2],
                      arrowprops=dict(arrowstyle="-|>", color=color, lw=1.5, mutation_scale=12))


def _draw_clearance_strip(axes: Any, log: Mapping[str, Any]) -> None:
    t = np.asarray(log["t"], dtype=float)
    index = _thin(t.size)
    los = _column(log, "los_clearance")[:, 0].astype(float)
    axes.plot(t[index], np.where(los[index] >= NO_OBSTACLE, np.nan, los[index]), color=COLORS["camera"])
    axes.axhline(0.0, color="black", lw=0.8)
    _shade(axes, t, _column(log, "occluded")[:, 0].astype(bool), COLORS["occluded"], "occluded")
    axes.set_xlabel("time [s]")
    axes.set_ylabel("line-of-sight\nclearance [m]")
    axes.grid(alpha=0.3)


def plot_topdown(log: Mapping[str, Any], scenario: Scenario | None, path: str | Path, title: str = "") -> Path:
    """One run seen from above (one column of Fig. 2)."""
    figure = Figure(figsize=(6, 7), layout="constrained")
    top, strip = figure.subplots(2, 1, height_ratios=(3, 1))
    _draw_topdown(top, log, scenario, title or (scenario.name if scenario else "run"))
    _draw_clearance_strip(strip, log)
    return _save(figure, Path(path))


def plot_fig2(log_a: Mapping[str, Any], log_b: Mapping[str, Any], scenario_a: Scenario | None,
              scenario_b: Scenario | None, path: str | Path,
              titles: Sequence[str] = ("target tracking only", "target tracking keeping visibility")) -> Path:
    """The paper's Fig. 2: two runs side by side, seen from above, with their clearance below.

    Args:
        log_a, log_b: Logs of the two runs (left, right).
        scenario_a, scenario_b: Their scenarios (robot and obstacles); ``None``
            draws only the target and the clearance.
        path: The PNG file to write.
        titles: Titles of the two columns.

    Returns:
        ``path``.
    """
    figure = Figure(figsize=(12, 7.5), layout="constrained")
    grid = figure.subplots(2, 2, height_ratios=(3, 1))
    for column, (log, scenario, title) in enumerate(zip((log_a, log_b), (scenario_a, scenario_b), titles)):
        _draw_topdown(grid[0, column], log, scenario, title)
        _draw_clearance_strip(grid[1, column], log)
    # The same scale for both columns, so the two runs compare at a glance.
    FigureCanvasAgg(figure).draw()
    for row in (0, 1):
        xs = [grid[row, c].get_xlim() for c in (0, 1)]
        ys = [grid[row, c].get_ylim() for c in (0, 1)]
        for c in (0, 1):
            grid[row, c].set_xlim(min(x[0] for x in xs), max(x[1] for x in xs))
            grid[row, c].set_ylim(min(y[0] for y in ys), max(y[1] for y in ys))
    for c in (0, 1):
        grid[0, c].set_aspect("equal", adjustable="box")
    figure.suptitle("Fig. 2: " + " vs. ".join(titles), fontsize=12)
    return _save(figure, Path(path))


def plot_run(log: Mapping[str, Any], scenario: Scenario | None, folder: str | Path) -> list[Path]:
    """Every plot of one run, written into ``folder``.

    Returns:
        The paths written: ``range_angles.png``, ``clearance.png``, ``joints.png``,
        ``topdown.png``.
    """
    folder = Path(folder)
    name = scenario.name if scenario is not None else "run"
    goal = None
    joint_names = None
    limits: tuple[np.ndarray, np.ndarray] | None = None
    units: list[str] | None = None
    if scenario is not None:
        goal = next((task.params["range_goal"] for task in scenario.tasks if task.type == "tracking"), None)
        robot = cached_robot(scenario.robot.model, scenario.robot.mobile_base)
        joint_names = robot.coordinate_names
        limits = (np.asarray(robot.model.lowerPositionLimit), np.asarray(robot.model.upperPositionLimit))
        units = _coordinate_units(robot.model)
    return [
        plot_range_angles(log, folder / "range_angles.png", range_goal=goal, title=f"{name}: range and bearing"),
        plot_clearance(log, folder / "clearance.png", title=f"{name}: clearance"),
        plot_joints(log, folder / "joints.png", joint_names=joint_names, title=f"{name}: joints", limits=limits,
                    units=units),
        plot_topdown(log, scenario, folder / "topdown.png", title=name),
    ]


def _coordinate_units(model: Any) -> list[str]:
    """One unit per configuration coordinate: "m" for prismatic joints, "rad" for revolute
    ones, "" for the cos/sin pair of a continuous joint (and free-flyer quaternions)."""
    units: list[str] = []
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        kind = joint.shortname()
        if joint.nq == 1:
            units.append("m" if "Prismatic" in kind or kind.startswith("JointModelP") else "rad")
        else:
            units += [""] * joint.nq
    return units
