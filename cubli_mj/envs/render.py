"""Images of an environment through MuJoCo's renderer (``render_mode="rgb_array"``).

MuJoCo needs an OpenGL context. Without a display that is a headless backend, chosen by the environment variable
``MUJOCO_GL`` when MuJoCo is imported: ``egl`` (GPU or Mesa's software EGL) or ``osmesa``. Where none works, the
renderer is refused at the environment's construction with one line saying so (:class:`RenderUnavailable`); the
alternative that needs no OpenGL is a rerun recording of the episode (``record=True``, ``env.unwrapped.
write_rerun(path)``).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np


class RenderUnavailable(RuntimeError):
    """No OpenGL context could be made for MuJoCo's renderer in this process."""


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


class Renderer:
    """An RGB image (height, width, 3) uint8 of a model's state, from a camera that follows the robot's centre of
    mass at a fixed distance (3.5 times the robot's radius about it at the first frame), 20 deg above the
    horizon."""

    def __init__(self, model, height: int, width: int):
        backend = os.environ.get("MUJOCO_GL", "")
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # the backends fail in many ways (FatalError, ImportError, GLFW's errors)
            raise RenderUnavailable(
                f"render_mode='rgb_array' needs an OpenGL context and this process has none (MUJOCO_GL="
                f"{backend!r}; {_first_line(exc)}): set MUJOCO_GL=egl (or osmesa) before Python imports mujoco, or "
                "make the environment with record=True and write the episode with env.unwrapped.write_rerun(PATH)"
            ) from None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = 0.0  # set at the first frame, from the robot's size
        self._camera.elevation = -20.0
        self._camera.azimuth = 135.0

    def render(self, model, data) -> np.ndarray:
        center = data.subtree_com[1] if model.nbody > 1 else model.stat.center
        if self._camera.distance == 0.0:
            robot = model.geom_bodyid > 0
            radius = np.linalg.norm(data.geom_xpos[robot] - center, axis=1) + model.geom_rbound[robot]
            self._camera.distance = 3.5 * float(radius.max(initial=0.0) or model.stat.extent)
        self._camera.lookat[:] = center
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()
