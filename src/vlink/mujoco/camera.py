"""A camera that sees the target by rendering the MuJoCo scene and detecting it in the image.

:class:`RenderedCamera` stands where vlink's :class:`vlink.SimulatedCamera` stands, for
every virtual link of the chain at once (the ``Sensor`` protocol of the simulation loop:
``measure(q_robot, target_in_world, t) -> list[Measurement]`` and ``extras()``). Its
measurements come from pixels: what the MuJoCo scene shows (the plant's state) is what
it measures, so occlusion, partial views and the field of view are those of the image.

Intrinsics: square pixels, principal point at the image centre, focal length
``f = (H / 2) / tan(fovy / 2)`` [px] from MuJoCo's vertical ``fovy``. A spatial link's
``fovy`` is its vertical ``fov``; the image's horizontal field of view is then
``2 atan(tan(fovy / 2) W / H)``, and a warning says when it differs from the link's
horizontal ``fov`` by more than ``fov_tolerance`` (choose W / H = tan(h/2) / tan(v/2)).
A planar link's ``fovy`` is set from its horizontal ``fov`` and the image's aspect.

Statuses: the detector's ``"ok"``, ``"partial"`` (values given), ``"not_found"``; and,
as vlink's simulated camera, ``"out_of_fov"`` / ``"out_of_range"`` (no values) when a
detection lies outside the link's pseudo-joint limits (the controller's bounds).
Planar links report ``theta = -pan`` and ``r = range cos(tilt)`` (the optical frame of a
planar camera has x right = -y of the planar frame).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput, SingularConfiguration
from vlink.sim.camera import Measurement
from vlink.validation import as_float, as_image_size, as_vector

from .detector import BlobDetector
from .render import RGBDRenderer
from .scene import MujocoScene

DEFAULT_SIZE = (160, 120)  # [px] (width, height)
# q_robot passed to measure() may differ from the scene's state by this much [rad or m].
STATE_TOLERANCE = 1e-6


class RenderedCamera:
    """Renders each virtual link's camera and detects the target sphere in it.

    Args:
        scene: The scene (shared with the plant, so the images show the plant's state).
        size: Image (width, height) [px], each > 0, at most (1920, 1080).
        detector: Options of :class:`vlink.mujoco.BlobDetector` (``max_angle``,
            ``min_value``, ``min_pixels``, ``occlusion_margin``); colour and radius are the scene's target's.
        fov_tolerance: Largest difference [deg] between the image's horizontal field of
            view and a spatial link's before a warning.

    Raises:
        InvalidInput: a bad argument (named).
        RenderingUnavailable: no OpenGL context can be made.
    """

    def __init__(
        self,
        scene: MujocoScene,
        *,
        size: Any = DEFAULT_SIZE,
        detector: dict[str, Any] | None = None,
        fov_tolerance: float = 0.5,
    ) -> None:
        if not isinstance(scene, MujocoScene):
            raise InvalidInput("scene", type(scene).__name__, "a vlink.mujoco.MujocoScene")
        self.width, self.height = as_image_size("size", size)
        self.fov_tolerance = as_float("fov_tolerance", fov_tolerance, nonnegative=True, unit="deg")
        self.scene = scene
        self.chain = scene.chain
        self.detector = BlobDetector(scene.target_rgb, scene.target_radius, **(detector or {}))
        model = scene.model
        self.focal = []
        for link, camera_id in zip(self.chain.links, scene.camera_ids):
            if link.kind == "planar":
                half = math.radians(link.fov[0]) / 2.0
                model.cam_fovy[camera_id] = math.degrees(2.0 * math.atan(math.tan(half) * self.height / self.width))
            fovy = math.radians(float(model.cam_fovy[camera_id]))
            focal = (self.height / 2.0) / math.tan(fovy / 2.0)
            horizontal = math.degrees(2.0 * math.atan(self.width / 2.0 / focal))
            if link.kind == "spatial" and abs(horizontal - link.fov[0]) > self.fov_tolerance:
                warnings.warn(
                    f"camera of link {link.name!r}: the {self.width}x{self.height} image spans {horizontal:.2f} deg "
                    f"horizontally, the link's fov {link.fov[0]:.2f} deg (fovy {link.fov[1]:.2f} deg); "
                    f"a width/height of {math.tan(math.radians(link.fov[0]) / 2) / math.tan(fovy / 2):.4f} matches",
                    stacklevel=2,
                )
            self.focal.append(focal)
        self.renderer = RGBDRenderer(model, self.width, self.height)
        self.last_images: list[tuple[np.ndarray, np.ndarray]] = []
        self.last_detections: list[Any] = []
        self._extras: dict[str, float] = {}

    def measure(self, q_robot: Any, target_in_world: Any, t: float) -> list[Measurement]:
        """Render every link's camera and detect the target; one :class:`vlink.Measurement` per link.

        The image shows the scene's state: the robot as the plant holds it (``q_robot``
        must be that configuration, to :data:`STATE_TOLERANCE`), the target moved to
        ``target_in_world`` [m] and the obstacles to their poses at ``t`` [s].
        ``true_values`` are ``chain.virtual_coordinates(q_robot, target_in_world, link)``.

        Raises:
            InvalidInput: ``q_robot`` is not the scene's configuration, or bad shapes.
        """
        import mujoco

        scene = self.scene
        q_robot = self.chain.check_q_robot(q_robot)
        shown = scene.robot_q()
        if np.max(np.abs(shown - q_robot), initial=0.0) > STATE_TOLERANCE:
            raise InvalidInput("q_robot", q_robot.tolist(), "the configuration the scene shows (plant.configuration())",
                               f"it differs by {np.max(np.abs(shown - q_robot)):.3g}")
        t = float(t)
        target = as_vector("target_in_world", target_in_world, 3)
        scene.place(t, target)
        mujoco.mj_kinematics(scene.model, scene.data)
        mujoco.mj_camlight(scene.model, scene.data)
        measurements, images, detections = [], [], []
        extras: dict[str, float] = {"render_time": 0.0, "detect_time": 0.0}
        for index, (link, camera_id) in enumerate(zip(self.chain.links, scene.camera_ids)):
            start = time.perf_counter()
            rgb, depth = self.renderer.render(scene.data, camera_id)
            rendered = time.perf_counter()
            detection = self.detector.detect(rgb, depth, self.focal[index])
            extras["render_time"] += rendered - start
            extras["detect_time"] += time.perf_counter() - rendered
            try:
                truth = self.chain.virtual_coordinates(q_robot, target, index)
            except SingularConfiguration:
                truth = None
            values, status = self._values(link, detection)
            measurements.append(Measurement(values, status, truth))
            images.append((rgb, depth))
            detections.append(detection)
            extras.update(_link_extras(link, detection, values, truth))
        self.last_images, self.last_detections, self._extras = images, detections, extras
        return measurements

    def _values(self, link, detection) -> tuple[np.ndarray | None, str]:
        if detection.values is None:
            return None, detection.status
        pan, tilt, distance = detection.values
        values = np.array([pan, tilt, distance]) if link.kind == "spatial" else np.array([-pan, distance * math.cos(tilt)])
        if values[-1] < link.lower[-1] or values[-1] > link.upper[-1]:
            return None, "out_of_range"
        if np.any(values[:-1] < link.lower[:-1]) or np.any(values[:-1] > link.upper[:-1]):
            return None, "out_of_fov"
        return values, detection.status

    def extras(self) -> dict[str, float]:
        """Log values of the last :meth:`measure`: ``render_time``, ``detect_time`` [s] (wall clock,
        all links), and per link ``{name}_pixels``, ``{name}_found`` (1 or 0), ``{name}_partial``
        (1 or 0) and the errors against the truth ``{name}_{coordinate}_error`` [rad or m]
        (0 when nothing was measured: read them with ``_found``)."""
        return dict(self._extras)

    def close(self) -> None:
        """Free the renderer's GL resources."""
        self.renderer.close()

    def __repr__(self) -> str:
        return f"RenderedCamera({self.width}x{self.height}, links={[link.name for link in self.chain.links]})"


def _link_extras(link, detection, values, truth) -> dict[str, float]:
    out = {
        f"{link.name}_pixels": float(detection.pixels),
        f"{link.name}_found": 1.0 if values is not None else 0.0,
        f"{link.name}_partial": 1.0 if detection.status == "partial" else 0.0,
    }
    for i, coordinate in enumerate(link.coordinate_names):
        error = 0.0
        if values is not None and truth is not None:
            error = float(values[i] - truth[i])
        out[f"{link.name}_{coordinate}_error"] = error
    return out
