"""Shared test setup for tests/runtime."""

from __future__ import annotations

import os

# Offscreen rendering on a headless machine (EGL), before anything imports mujoco.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
