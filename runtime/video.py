"""Seeing the simulated arm: offscreen rendering to an mp4, and the MuJoCo viewer.

Both work on the plant's own ``mujoco.MjModel`` / ``MjData`` (the video through
``Plant.renderer`` / ``Plant.render``, the viewer on ``Plant.model`` / ``Plant.data``),
so what is drawn is exactly what is simulated.

MuJoCo picks its OpenGL backend when it is first imported (``MUJOCO_GL``), so
``choose_gl_backend()`` must run before anything imports ``mujoco`` — i.e.
before ``runtime.plant`` is imported. Headless rendering uses EGL, with OSMesa
as the fall-back; where neither exists a ``VideoError`` says so.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from runtime.errors import CosmosError

DEFAULT_FPS = 30
DEFAULT_SIZE = (640, 480)
"""Width, height in pixels (within the model's offscreen buffer, 1280 × 720)."""


class VideoError(CosmosError):
    """Rendering is not possible here (no GL backend, no display, no ffmpeg)."""


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` for offscreen rendering if the user has not, and return it.

    EGL where its library exists, else OSMesa. Must run before ``mujoco`` is
    imported; if it already was, the backend it chose is kept (and returned).
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen or "mujoco" in sys.modules:
        return chosen or "glfw"
    if ctypes.util.find_library("EGL"):
        chosen = "egl"
    elif ctypes.util.find_library("OSMesa"):
        chosen = "osmesa"
    else:
        raise VideoError(
            "cannot render offscreen: neither EGL (libEGL) nor OSMesa (libOSMesa) is "
            "installed; install one (e.g. apt-get install libegl1) or set MUJOCO_GL"
        )
    os.environ["MUJOCO_GL"] = chosen
    if chosen == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return chosen


class VideoRecorder:
    """Records frames of a plant to an mp4 at ``fps`` frames per *simulated* second.

    ``plant`` is a ``runtime.plant.Plant`` (its ``renderer``, ``camera`` and
    ``render``). Call ``capture(t_s)`` every servo tick (cheap when no frame is
    due), then ``close()``. Usable as a context manager.
    """

    def __init__(
        self,
        path: str | Path,
        plant: Any,
        *,
        fps: int = DEFAULT_FPS,
        size: tuple[int, int] = DEFAULT_SIZE,
    ) -> None:
        choose_gl_backend()
        import imageio.v2 as imageio

        self.path = Path(path)
        self.fps = int(fps)
        self.frames = 0
        self._plant = plant
        width, height = size
        try:
            self._renderer = plant.renderer(width, height)
        except Exception as exc:  # the GL backend failed to come up
            raise VideoError(
                f"cannot render offscreen with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: "
                f"{exc}"
            ) from exc
        self._camera = plant.camera()  # fixed for the whole video: a steady picture
        self._next_t_s = -np.inf
        try:
            self._writer = imageio.get_writer(
                str(self.path), fps=self.fps, codec="libx264", quality=7, macro_block_size=8
            )
        except Exception as exc:
            self._renderer.close()
            raise VideoError(f"cannot write {self.path}: {exc}") from exc

    def capture(self, t_s: float) -> None:
        """Render a frame if one is due at simulated time ``t_s``."""
        if t_s < self._next_t_s:
            return
        self._next_t_s = (np.floor(t_s * self.fps + 1e-9) + 1.0) / self.fps
        self._writer.append_data(self._plant.render(self._renderer, self._camera))
        self.frames += 1

    def close(self) -> None:
        try:
            self._writer.close()
        finally:
            self._renderer.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def display_available() -> str | None:
    """None if an on-screen window can be opened, else the reason why not."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display (DISPLAY is not set): --view needs a desktop; try --video out.mp4"
    if os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa"):
        return (
            f"MUJOCO_GL={os.environ['MUJOCO_GL']} is headless; unset it to use --view "
            "(or record with --video)"
        )
    try:
        import mujoco.viewer  # noqa: F401  (needs glfw)
    except Exception as exc:
        return f"the MuJoCo viewer is unavailable: {exc}"
    return None


class Viewer:
    """The MuJoCo passive viewer on a plant; ``sync()`` redraws (call it every few ms)."""

    def __init__(self, model: Any, data: Any) -> None:
        reason = display_available()
        if reason is not None:
            raise VideoError(reason)
        import mujoco.viewer

        try:
            self._handle = mujoco.viewer.launch_passive(model, data)
        except Exception as exc:
            raise VideoError(f"cannot open the MuJoCo viewer: {exc}") from exc

    @property
    def running(self) -> bool:
        return bool(self._handle.is_running())

    def sync(self) -> None:
        if self._handle.is_running():
            self._handle.sync()

    def close(self) -> None:
        self._handle.close()
