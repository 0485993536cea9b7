"""Offscreen RGB + depth rendering of MuJoCo cameras, in one pass per frame.

Why not ``mujoco.Renderer``: it renders colour and depth in two passes, and its GL context
and buffers are private. This class owns one GL context (``mujoco.GLContext``, chosen by
``MUJOCO_GL``), one ``MjrContext`` and one ``MjvScene``, and reads colour and depth of
the same ``mjr_render`` back together.

Depth: MuJoCo 3.3 and later render with a reversed, floating-point depth buffer
(``readDepthMap = mjDEPTH_ZEROFAR``: 1 at the near plane, 0 at the far plane); older
versions with the classic one (0 near, 1 far). Both are converted to metric depth along
the optical axis (the camera's -z), not along the pixel's ray; pixels where nothing was
drawn (at the far plane) get ``inf``. Images come back from OpenGL bottom row first and
are flipped upright (row 0 at the top).

Only the robot's visual geoms (group 1) and the scene's (group 2: floor, target,
obstacles) are drawn: not the robot's collision copies (group 0) nor hidden obstacles.
"""

from __future__ import annotations

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.validation import as_image_size

from . import GL_CHOICE
from .errors import RenderingUnavailable

DRAWN_GROUPS = (1, 2)


def _mujoco_version() -> tuple[int, int]:
    import mujoco

    major, minor = mujoco.__version__.split(".")[:2]
    return int(major), int(minor)


class RGBDRenderer:
    """Renders any camera of ``model`` at ``width`` x ``height`` [px]: upright RGB and metric depth.

    Args:
        model: The MjModel (its offscreen buffer is enlarged to the size when smaller).
        width: Image width [px], in [1, 1920].
        height: Image height [px], in [1, 1080].

    Raises:
        RenderingUnavailable: no OpenGL context can be made (says which MUJOCO_GL values
            were considered and what to install).
        InvalidInput: a bad size.
    """

    def __init__(self, model, width: int, height: int) -> None:
        import mujoco

        self.width, self.height = as_image_size("size", (width, height))
        self.model = model
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self._gl = None
        try:
            self._gl = mujoco.GLContext(self.width, self.height)
            self._gl.make_current()
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        except Exception as error:  # noqa: BLE001 - EGL/OSMesa/GLFW raise many types
            self._free_gl()
            raise RenderingUnavailable(GL_CHOICE, f"{type(error).__name__}: {error}") from error
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._context)
        self.reversed_depth = _mujoco_version() >= (3, 3)
        if self.reversed_depth:
            self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * int(model.ngeom)))
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for group in DRAWN_GROUPS:
            self._option.geomgroup[group] = 1
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._depth = np.empty((self.height, self.width), dtype=np.float32)
        extent = float(model.stat.extent)
        self.near = float(np.float32(model.vis.map.znear * extent))  # [m]
        self.far = float(np.float32(model.vis.map.zfar * extent))  # [m]

    def render(self, data, camera_id: int) -> tuple[np.ndarray, np.ndarray]:
        """One frame of camera ``camera_id`` of the state ``data`` (kinematics must be current).

        Returns:
            ``(rgb, depth)``: (H, W, 3) uint8 upright, and (H, W) float64 depth along the
            optical axis [m], ``inf`` where nothing was drawn.
        """
        import mujoco

        if self._gl is None:
            raise InvalidInput("renderer", "closed", "a renderer that was not closed")
        if not 0 <= int(camera_id) < self.model.ncam:
            raise InvalidInput("camera_id", camera_id, f"a camera id in [0, {self.model.ncam - 1}]")
        self._gl.make_current()
        self._camera.fixedcamid = int(camera_id)
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._context)
        return np.flipud(self._rgb).copy(), np.flipud(self._metric_depth(self._depth))

    def _metric_depth(self, buffer: np.ndarray) -> np.ndarray:
        """OpenGL depth-buffer values -> depth along the optical axis [m] (float32 constants, as GL's)."""
        near, far = np.float32(self.near), np.float32(self.far)
        z = buffer.astype(np.float64)
        depth: np.ndarray
        if self.reversed_depth:
            # Reversed Z: window depth = c' + d' / z_eye with c' = -0.5 c - 0.5, d' = -0.5 d of
            # glFrustum's c = -(f + n) / (f - n), d = -2 f n / (f - n); depth = d' / (buffer + c').
            c = -(far + near) / (far - near)
            d = -(np.float32(2) * far * near) / (far - near)
            c_rev, d_rev = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
            background = z <= 0.0
            depth = d_rev / np.where(background, 1.0, z + c_rev)
        else:
            background = z >= 1.0
            depth = near / (1.0 - np.where(background, 0.0, z) * (1.0 - near / far))
        depth[background] = np.inf
        return depth

    def close(self) -> None:
        """Free the GL resources (the renderer cannot be used afterwards)."""
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._free_gl()

    def _free_gl(self) -> None:
        if self._gl is not None:
            try:
                self._gl.free()
            except Exception:  # noqa: BLE001 - freeing a half-made context
                pass
            self._gl = None

    def __enter__(self) -> RGBDRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
