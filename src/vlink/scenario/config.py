r"""The validated scenario: a tree of frozen dataclasses (:class:`Scenario`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vlink.vocabulary import COORDINATES
from vlink.exceptions import ScenarioError
from vlink.scenario.parsers import MAX_STEPS
from vlink.vocabulary import FORM_FOR_METHOD

# -- the tree of dataclasses -------------------------------------------------------------


@dataclass(frozen=True)
class RobotConfig:
    """``[robot]``. ``model`` is a robot name, or the absolute path of a URDF; ``camera_offset``
    (xyz [m], rpy [rad]) is ``None`` when the camera is at its frame."""

    model: str
    mobile_base: str
    locked_joints: Mapping[str, float]
    camera: str
    q0: tuple[float, ...]
    camera_offset: tuple[float, ...] | None = None
    collision: str = "capsules"
    line_of_sight_exclude: tuple[str, ...] = ()


@dataclass(frozen=True)
class VirtualLinkConfig:
    """``[virtual_link]``. ``fov`` [deg] is (horizontal, vertical); planar: (h, h)."""

    kind: str
    fov: tuple[float, float]
    depth_range: tuple[float, float]
    line_of_sight_radius: float

    @property
    def dim(self) -> int:
        """Number of virtual coordinates (and of target coordinates): 2 planar, 3 spatial."""
        return 2 if self.kind == "planar" else 3

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """The virtual coordinates in the chain's order: angles first, range last."""
        return COORDINATES[self.kind]


@dataclass(frozen=True)
class EstimatorConfig:
    """``[target.estimator]``: time_constant [s], hold_time [s], gate [m] (0: off), and the
    search for a lost target: search (on/off), search_gain [1/s], search_speed [rad/s],
    search_angle [rad]."""

    time_constant: float
    hold_time: float
    gate: float
    search: bool = True
    search_gain: float = 2.0
    search_speed: float = 1.0
    search_angle: float = 1.5707963267948966


@dataclass(frozen=True)
class TargetConfig:
    """``[target]``. Keys that do not apply to ``trajectory`` are ``None``.

    Positions and velocities have 2 components (planar) or 3 (spatial).
    ``velocity`` is ``None`` unless ``trajectory == "linear"``; ``speed`` and
    ``times`` are the two ways to time waypoints (one is ``None``).
    """

    trajectory: str
    start: tuple[float, ...] | None
    velocity: tuple[float, ...] | None
    center: tuple[float, ...] | None
    radius: float | None
    angular_velocity: float | None
    axis: tuple[float, ...] | None
    phase: float | None
    points: tuple[tuple[float, ...], ...] | None
    speed: float | None
    times: tuple[float, ...] | None
    velocity_known: bool
    jump_time: float | None
    jump_offset: tuple[float, ...]
    estimator: EstimatorConfig


@dataclass(frozen=True)
class FaultsConfig:
    """``[sensor.faults]``: injected sensor faults, all off by default."""

    dropout_probability: float
    burst_probability: float
    burst_length: int
    outlier_probability: float
    outlier_magnitude: tuple[float, ...]

    @property
    def active(self) -> bool:
        """True when any fault can happen."""
        return any(p > 0.0 for p in (self.dropout_probability, self.burst_probability, self.outlier_probability))


@dataclass(frozen=True)
class SensorConfig:
    """``[sensor]``: ``noise`` std (range [m], then the angles [rad]), ``occlusion``, ``faults``."""

    noise: tuple[float, ...]
    occlusion: bool
    faults: FaultsConfig


@dataclass(frozen=True)
class SimulatorConfig:
    """``[simulator]``: what closes the loop (``engine``) and, for MuJoCo, the camera images,
    the target's look and the servos (docs/mujoco.md)."""

    engine: str
    camera_width: int
    camera_height: int
    target_radius: float
    target_color: tuple[float, float, float]
    servo_frequency: float
    servo_damping: float
    timestep: float


@dataclass(frozen=True)
class TaskConfig:
    """One ``[[tasks]]`` entry.

    Attributes:
        type: One of :data:`TASK_TYPES`.
        level: Priority level, 0 highest, dense (0, 1, 2, ...); equal levels share.
        params: Every key of the type (defaults filled in), read-only; vectors are tuples.
    """

    type: str
    level: int
    params: Mapping[str, Any]

    def __getitem__(self, key: str) -> Any:
        return self.params[key]

    def resolved_form(self, method: str) -> str:
        """The avoidance ``form`` this task takes under ``method`` (resolves ``"auto"``)."""
        form = self.params["form"]
        return FORM_FOR_METHOD[method] if form == "auto" else form


@dataclass(frozen=True)
class SolverConfig:
    """``[solver]``. ``weights`` has ``robot.nv + dim`` entries, or is ``None`` (all 1)."""

    method: str
    backend: str
    damping: float
    damping_threshold: float  # 0: constant damping
    weights: tuple[float, ...] | None
    strict: bool


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: plots, animation (bools), folder (relative to the working directory)."""

    plots: bool
    animation: bool
    folder: str


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``docs/scenarios.md`` for every key).

    Attributes:
        name: Name of the scenario.
        dt: Control period [s].
        duration: Length of the run [s].
        seed: Seed of every random draw.
        robot, virtual_link, target, sensor, solver, output: The sections.
        obstacles: One read-only mapping per obstacle with the keys of
            :func:`vlink.World.from_data` that apply to its shape (``shape``,
            ``radius``, ``length``, ``size``, ``position``, ``rpy``, ``velocity``,
            ``name``); :meth:`obstacle_data` gives plain dicts.
        tasks: The tasks, highest priority first.
        source: The file it was read from, or ``"<string>"``.
        description: One line about it.
        max_steps: The longest run allowed, in steps (``duration / dt`` above it is refused).
    """

    name: str
    dt: float
    duration: float
    seed: int
    robot: RobotConfig
    virtual_link: VirtualLinkConfig
    target: TargetConfig
    sensor: SensorConfig
    simulator: SimulatorConfig
    obstacles: tuple[Mapping[str, Any], ...]
    tasks: tuple[TaskConfig, ...]
    solver: SolverConfig
    output: OutputConfig
    source: str
    description: str = ""
    max_steps: int = MAX_STEPS

    @property
    def steps(self) -> int:
        """Number of control steps: ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def obstacle_data(self) -> list[dict[str, Any]]:
        """The obstacles as new plain dicts (lists for vectors), for ``vlink.World.from_data``
        (without ``appear_time``: see :meth:`appear_times`)."""
        return [{k: list(v) if isinstance(v, tuple) else v for k, v in o.items() if k != "appear_time"}
                for o in self.obstacles]

    def appear_times(self) -> tuple[float | None, ...]:
        """Each obstacle's ``appear_time`` [s], ``None`` for one present from the start."""
        return tuple(o.get("appear_time") for o in self.obstacles)

    def levels(self) -> list[list[TaskConfig]]:
        """The tasks grouped by level, highest priority first."""
        groups: dict[int, list[TaskConfig]] = {}
        for task in self.tasks:
            groups.setdefault(task.level, []).append(task)
        return [groups[level] for level in sorted(groups)]

    def to_dict(self) -> dict[str, Any]:
        """The scenario as TOML-like data (every default filled in); loads back to an equal one."""
        from vlink.scenario.dump import (
            scenario_to_dict,  # dump and validate read these classes: imported late
        )

        return scenario_to_dict(self)

    def with_overrides(self, overrides: Mapping[str, Any] | None = None, **changes: Any) -> Scenario:
        """A copy with some keys changed, validated again like a file.

        Args:
            overrides: Dotted keys to set, e.g. ``{"target.velocity_known": False,
                "tasks[2].gain": 0.5}``.
            **changes: Top-level keys (``name``, ``dt``, ``duration``, ``seed``,
                ``description``) and the shortcuts ``method``, ``backend``,
                ``damping``, ``strict`` (solver), ``folder``, ``plots``, ``animation``
                (output), ``noise``, ``occlusion`` (sensor).

        Raises:
            ScenarioError: an unknown key or a bad value.
        """
        from vlink.scenario.validate import (  # validate builds these classes
            base_dir_of,
            set_dotted,
            validate_document,
        )

        data = self.to_dict()
        shortcuts = {"method": "solver", "backend": "solver", "damping": "solver", "strict": "solver",
                     "folder": "output", "plots": "output", "animation": "output",
                     "noise": "sensor", "occlusion": "sensor", "engine": "simulator"}
        dotted = dict(overrides or {})
        for key, value in changes.items():
            if key in shortcuts:
                dotted[f"{shortcuts[key]}.{key}"] = value
            elif key in ("name", "dt", "duration", "seed", "description"):
                dotted[key] = value
            else:
                raise ScenarioError(self.source, key, value, "a top-level key (name, dt, duration, seed, "
                                    "description) or one of " + ", ".join(shortcuts))
        for key, value in dotted.items():
            set_dotted(data, key, value, self.source)
        if "name" in changes and "output.folder" not in dotted and "folder" not in changes:
            if data["output"]["folder"] == f"runs/{self.name}":
                data["output"]["folder"] = f"runs/{changes['name']}"
        return validate_document(data, self.source, base_dir_of(self.source), Path(self.source).stem)


