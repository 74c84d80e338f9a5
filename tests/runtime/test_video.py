"""runtime/video.py: the force arrow, the caption, the annotated frame, the viewer's set-up."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest

from runtime import robots, video
from runtime.plant import Plant, PlantConfig


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(PlantConfig())


def test_force_arrow_ends_beside_the_tip_and_points_along_the_force(plant: Plant) -> None:
    scene = mujoco.MjvScene(plant.model, maxgeom=4)
    tip = np.array([0.6, -0.15, 0.46])
    aside = np.array([0.03, 0.0, 0.0])
    F = np.array([0.0, 0.0, -5.0])  # pressing down with 5 N
    assert video.force_arrow(scene, tip, F, aside)
    g = scene.geoms[0]
    assert scene.ngeom == 1 and g.type == mujoco.mjtGeom.mjGEOM_ARROW
    axis = np.asarray(g.mat).reshape(3, 3)[:, 2]
    assert axis == pytest.approx([0.0, 0.0, -1.0], abs=1e-6)
    length = 5.0 * video.ARROW_M_PER_N
    drawn_end = np.asarray(g.pos) + axis * g.size[2] * video.ARROW_DRAWN_FRACTION
    assert drawn_end == pytest.approx(tip + aside, abs=1e-6)
    assert np.asarray(g.pos) == pytest.approx(tip + aside + [0.0, 0.0, length], abs=1e-6)
    # out of contact: nothing drawn; an impact peak is clipped
    assert not video.force_arrow(scene, tip, np.array([0.0, 0.0, 0.05]))
    assert video.force_arrow(scene, tip, np.array([1e3, 0.0, 0.0]))
    assert scene.geoms[1].size[2] * video.ARROW_DRAWN_FRACTION == pytest.approx(
        video.ARROW_MAX_M)


def test_force_arrow_stops_when_the_scene_is_full(plant: Plant) -> None:
    scene = mujoco.MjvScene(plant.model, maxgeom=1)
    F = np.array([0.0, 0.0, -5.0])
    assert video.force_arrow(scene, np.zeros(3), F)
    assert not video.force_arrow(scene, np.zeros(3), F) and scene.ngeom == 1


def test_camera_right_is_the_screen_right_of_a_free_camera() -> None:
    # azimuth 90: looking along +y, so the right is +x
    assert video.camera_right(90.0) == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)
    assert video.camera_right(0.0) == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)


def test_caption_says_the_time_the_arm_and_the_sensed_force() -> None:
    top, bottom = video.caption(0.5, np.array([0.0, 0.0, -5.56028, 0, 0, 0]), "PUMA 560",
                                ("oz", 0.27801385))
    assert top == "t =  0.500 s   PUMA 560"
    assert "Fz  -20.00 oz" in bottom and "|F| 5.56 N" in bottom
    assert video.caption(1.0, None, "")[1] == ""
    assert "Fz   -5.56 N" in video.caption(1.0, np.array([0.0, 0.0, -5.56]), "x")[1]


def test_write_text_draws_a_band_with_the_text() -> None:
    frame = np.full((240, 320, 3), 200, dtype=np.uint8)
    out = video.write_text(frame, ("t = 0.1 s", "sensed Fz -1.00 N"))
    assert out.shape == frame.shape and out.dtype == np.uint8
    band = out[:20]
    assert band.min() < 40 and band.max() > 200  # dark band, light letters
    assert (out[-50:] == 200).all()  # the scene below untouched


class _FakeHandle:
    def __init__(self) -> None:
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(Plant().model, maxgeom=8)
        self.texts: list[Any] = []
        self.synced = 0

    def lock(self) -> Any:
        import contextlib

        @contextlib.contextmanager
        def held() -> Any:
            self.locked = True
            try:
                yield
            finally:
                self.locked = False

        return held()

    locked = False

    def is_running(self) -> bool:
        return True

    def sync(self) -> None:
        assert not self.locked, "sync locks the viewer itself (a deadlock under lock())"
        self.synced += 1

    def set_texts(self, texts: Any) -> None:
        assert not self.locked, "set_texts locks the viewer itself (a deadlock under lock())"
        self.texts.append(texts)

    def close(self) -> None:
        pass


def test_viewer_opens_without_side_panels_framed_on_the_tool(
    plant: Plant, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mujoco.viewer

    calls: dict[str, Any] = {}
    handle = _FakeHandle()

    def fake_launch(model: Any, data: Any, **kw: Any) -> _FakeHandle:
        calls.update(kw)
        return handle

    monkeypatch.setattr(video, "display_available", lambda: None)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", fake_launch)
    v = video.Viewer(plant, robot="PUMA 560")
    assert calls == {"show_left_ui": False, "show_right_ui": False}
    cam = plant.camera()
    assert np.asarray(handle.cam.lookat) == pytest.approx(np.asarray(cam.lookat))
    assert (handle.cam.distance, handle.cam.azimuth) == (cam.distance, cam.azimuth)
    handle.cam.distance = 5.0  # the viewer thread's own default camera, once loaded
    v.sync(0.25, np.array([0.0, 0.0, -2.0]))
    assert handle.cam.distance == cam.distance  # framed again on the first syncs
    assert handle.synced == 1
    assert "PUMA 560" in handle.texts[-1][2] and "-2.00" in handle.texts[-1][2]


@pytest.mark.parametrize("name", robots.names())
def test_render_frame_draws_every_arm_with_its_caption(name: str) -> None:
    p = Plant(PlantConfig(robot=name))
    try:
        r = p.renderer(160, 120)
    except Exception as e:  # no OpenGL backend on this machine (MUJOCO_GL=egl/osmesa)
        pytest.skip(f"no offscreen OpenGL: {e}")
    try:
        img = video.render_frame(p, r, p.camera(), 0.25, np.array([0.0, 0.0, -5.56]),
                                 robots.get(name).title, ("oz", 0.27801385))
    finally:
        r.close()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img[30:].std() > 5  # the scene under the caption is not blank
    assert img[:8].max() > 200  # the caption's letters on its dark band
