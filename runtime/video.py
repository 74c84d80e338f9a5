"""Seeing the simulated arm: offscreen rendering to an mp4, and the MuJoCo viewer.

Both work on the plant's own ``mujoco.MjModel`` / ``MjData`` (the video through
``Plant.renderer``, the viewer on ``Plant.model`` / ``Plant.data``), so what is drawn
is exactly what is simulated: the arm's own link shapes (its model file's geoms), the
sensor and tool, the table. On top of the scene both draw the contact force the tool
exerts on the table as an arrow ending at the tool tip (``force_arrow``), and write
the time, the sensed force and the arm's name on the picture (``caption``). Both open
on the plant's camera (``Plant.camera``: framed on the tool and the surface); the
viewer hides MuJoCo's side panels.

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
ARROW_M_PER_N = 0.015
"""Length of the force arrow per newton (20 oz = 5.6 N draws 8.3 cm)."""
ARROW_MAX_M = 0.30
"""The arrow's longest (an impact peak is clipped to it)."""
ARROW_MIN_N = 0.2
"""Below this no arrow is drawn (out of contact)."""
ARROW_RGBA = (1.0, 0.15, 0.1, 0.9)
ARROW_WIDTH_M = 0.006
ARROW_DRAWN_FRACTION = 0.5
"""How much of an arrow geom's length (size[2]) MuJoCo's renderer draws (measured on
MuJoCo 4.0 frames: an arrow from a to b ends half-way)."""


ARROW_ASIDE_M = 0.035
"""The arrow is drawn this far beside the tool (towards the camera's right): along the
tool axis it would hide inside the tool."""


def camera_right(azimuth_deg: float) -> np.ndarray:
    """The horizontal unit vector to the right of a MuJoCo free camera at ``azimuth_deg``."""
    a = np.radians(azimuth_deg)
    return np.array([np.sin(a), -np.cos(a), 0.0])


def force_arrow(scene: Any, tip_m: np.ndarray, force_N: np.ndarray,
                aside_m: np.ndarray | None = None) -> bool:
    """Add an arrow for ``force_N`` (the force the tool exerts, (3,) or (6,), base frame, N)
    to a ``mujoco.MjvScene``: it ends at ``tip_m + aside_m`` (beside the contact point) and
    points along the force, ``ARROW_M_PER_N`` long per newton. False when the force is too
    small to draw or the scene is full."""
    import mujoco

    f = np.asarray(force_N, dtype=float)[:3]
    mag = float(np.linalg.norm(f))
    if mag < ARROW_MIN_N or scene.ngeom >= scene.maxgeom:
        return False
    length = min(mag * ARROW_M_PER_N, ARROW_MAX_M)
    to = np.asarray(tip_m, dtype=float) + (0.0 if aside_m is None else aside_m)
    u = f / mag
    start = to - u * length
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                        np.eye(3).flatten(), np.array(ARROW_RGBA, dtype=np.float32))
    # The renderer draws an arrow geom over ARROW_DRAWN_FRACTION of its length from its
    # start: aim it past the tip so the head lands on it.
    end = start + u * (length / ARROW_DRAWN_FRACTION)
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH_M, start, end)
    scene.ngeom += 1
    return True


def caption(t_s: float, force_N: np.ndarray | None, robot: str,
            force_unit: tuple[str, float] = ("N", 1.0)) -> tuple[str, str]:
    """The two lines written on a frame: the time and arm; the sensed force (base frame,
    in the script's unit and in N)."""
    top = f"t = {t_s:6.3f} s   {robot}".rstrip()
    if force_N is None:
        return top, ""
    f = np.asarray(force_N, dtype=float)[:3]
    name, size = force_unit
    parts = "  ".join(f"F{a} {v / size:+7.2f}" for a, v in zip("xyz", f, strict=True))
    unit = f" {name}" + (f"  (|F| {float(np.linalg.norm(f)):.2f} N)" if name != "N" else "")
    return top, f"sensed {parts}{unit}"


def write_text(frame: np.ndarray, lines: tuple[str, ...]) -> np.ndarray:
    """``frame`` (height, width, 3, uint8) with ``lines`` written top-left on a dark band."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    size = max(12, frame.shape[0] // 30)
    try:
        font: Any = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        font = ImageFont.load_default()
    lines = tuple(ln for ln in lines if ln)
    band = int(size * 1.35 * len(lines) + size * 0.6)
    draw.rectangle((0, 0, frame.shape[1], band), fill=(20, 20, 24))
    for i, ln in enumerate(lines):
        draw.text((int(size * 0.5), int(size * 0.3 + i * size * 1.35)), ln,
                  fill=(235, 235, 235), font=font)
    return np.asarray(img)


def render_frame(plant: Any, renderer: Any, camera: Any, t_s: float,
                 sensed_N: np.ndarray | None = None, robot: str = "",
                 force_unit: tuple[str, float] = ("N", 1.0)) -> np.ndarray:
    """One annotated RGB frame (height, width, 3) of the plant's current state: the scene,
    the contact-force arrow at the tool tip, the caption."""
    renderer.update_scene(plant.data, camera=camera)
    tip, _ = plant.tool_pose()
    force_arrow(renderer.scene, tip, plant.contact_force(),
                ARROW_ASIDE_M * camera_right(camera.azimuth))
    pixels = renderer.render()
    return write_text(pixels, caption(t_s, sensed_N, robot, force_unit))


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

    ``plant`` is a ``runtime.plant.Plant`` (its ``renderer``, ``camera``,
    ``tool_pose`` and ``contact_force``). Call ``capture(t_s, sensed_N)`` every servo
    tick (cheap when no frame is due), then ``close()``. Usable as a context manager.
    ``robot`` (the arm's name) and ``force_unit`` (the script's) go into the caption.
    """

    def __init__(
        self,
        path: str | Path,
        plant: Any,
        *,
        fps: int = DEFAULT_FPS,
        size: tuple[int, int] = DEFAULT_SIZE,
        robot: str = "",
        force_unit: tuple[str, float] = ("N", 1.0),
    ) -> None:
        choose_gl_backend()
        import imageio.v2 as imageio

        self.path = Path(path)
        self.fps = int(fps)
        self.frames = 0
        self._plant = plant
        self._robot = robot
        self._force_unit = force_unit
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

    def capture(self, t_s: float, sensed_N: np.ndarray | None = None) -> None:
        """Render a frame if one is due at simulated time ``t_s``; ``sensed_N`` (the sensed
        force, base frame, (3,) or (6,)) is written on it."""
        if t_s < self._next_t_s:
            return
        self._next_t_s = (np.floor(t_s * self.fps + 1e-9) + 1.0) / self.fps
        self._writer.append_data(render_frame(self._plant, self._renderer, self._camera, t_s,
                                              sensed_N, self._robot, self._force_unit))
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
    """The MuJoCo passive viewer on a plant; ``sync(t_s, sensed_N)`` redraws (call it every
    few ms). It opens without MuJoCo's side panels (Tab / Shift-Tab bring them back), on
    the plant's camera (framed on the tool and the surface), and draws the contact-force
    arrow and the caption like the video."""

    def __init__(self, plant: Any, *, robot: str = "",
                 force_unit: tuple[str, float] = ("N", 1.0)) -> None:  # fmt: skip
        reason = display_available()
        if reason is not None:
            raise VideoError(reason)
        import mujoco.viewer

        self._plant = plant
        self._robot = robot
        self._force_unit = force_unit
        try:
            self._handle = mujoco.viewer.launch_passive(
                plant.model, plant.data, show_left_ui=False, show_right_ui=False)
        except Exception as exc:
            raise VideoError(f"cannot open the MuJoCo viewer: {exc}") from exc
        self._framed = 0
        with self._handle.lock():
            self._frame()

    FRAME_SYNCS = 3
    """The viewer's thread puts its own default camera in place once it has loaded the
    model, after ``launch_passive`` returns: the plant's camera is set again on the first
    few syncs, after which the user's mouse owns it."""

    def _frame(self) -> None:
        cam, v = self._plant.camera(), self._handle.cam
        v.type = cam.type
        v.lookat[:] = cam.lookat
        v.distance, v.azimuth, v.elevation = cam.distance, cam.azimuth, cam.elevation

    @property
    def running(self) -> bool:
        return bool(self._handle.is_running())

    def sync(self, t_s: float | None = None, sensed_N: np.ndarray | None = None) -> None:
        h = self._handle
        if not h.is_running():
            return
        with h.lock():
            if self._framed < self.FRAME_SYNCS:
                self._framed += 1
                self._frame()
            h.user_scn.ngeom = 0
            tip, _ = self._plant.tool_pose()
            force_arrow(h.user_scn, tip, self._plant.contact_force(),
                        ARROW_ASIDE_M * camera_right(h.cam.azimuth))
        if t_s is not None:  # set_texts locks the viewer itself: outside our lock
            top, bottom = caption(t_s, sensed_N, self._robot, self._force_unit)
            h.set_texts((None, None, f"{top}\n{bottom}".strip(), None))
        h.sync()

    def close(self) -> None:
        self._handle.close()
