"""Pixel observations (``--obs pixels``): MuJoCo's tracking camera at 84x84 RGB.

The paper's agent sees the screen, "resized to an 84x84x3 RGB image" (Section
IV). v2f renders that size directly from the model's ``track`` camera (the one
that follows the robot's centre of mass) instead of resizing a larger frame.

An observation is ``frame_stack`` frames, newest last, channel-first and
flattened: (3k, 84, 84) as one uint8-valued float vector, so the vector envs,
rollout buffers and checkpoints treat it like any state vector. A new episode
starts with its first frame repeated k times.

Rendering needs an OpenGL backend. Headless, MuJoCo renders through EGL;
:func:`configure_rendering` sets ``MUJOCO_GL=egl`` and
``EGL_PLATFORM=surfaceless`` (software rendering, no display) unless the user
set their own, and :mod:`v2f_cli.envs.render_probe` says in one line what is
missing when no context can be made.

This module builds no env: the single-env helpers (:mod:`v2f_cli.envs.single`)
and the engines import it, not the other way round.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

#: The paper's input size.
FRAME_SIZE = 84
CHANNELS = 3
#: The camera every built-in MuJoCo model defines for following the robot.
CAMERA = "track"
#: What headless rendering needs here (software EGL, no display); a user's own values win.
RENDER_ENV = {"MUJOCO_GL": "egl", "EGL_PLATFORM": "surfaceless"}


def frame_dim(frame_stack: int) -> int:
    """Length of one flattened observation of ``frame_stack`` frames."""
    return frame_stack * CHANNELS * FRAME_SIZE * FRAME_SIZE


def configure_rendering() -> dict[str, str]:
    """Set the headless rendering variables the user has not set; returns those in effect."""
    for key, value in RENDER_ENV.items():
        os.environ.setdefault(key, value)
    return {key: os.environ[key] for key in RENDER_ENV}


def render_kwargs() -> dict[str, Any]:
    """What ``gym.make`` needs for a MuJoCo env that renders observations."""
    return {
        "render_mode": "rgb_array",
        "width": FRAME_SIZE,
        "height": FRAME_SIZE,
        "camera_name": CAMERA,
    }


def render_frame(env: Any) -> Any:
    """``env.render()`` in ``env``'s own OpenGL context. Gymnasium makes a MuJoCo env's
    context current when it creates the env's viewer (and on each render only when
    one env has two viewers), so with several envs in one process every copy renders
    in whichever context was made current last, and once a replay env in the same
    process has rendered and closed, the training copies' frames were no longer what
    they had been (tests/test_pixels.py)."""
    viewer = getattr(getattr(env.unwrapped, "mujoco_renderer", None), "viewer", None)
    if viewer is not None:
        viewer.make_context_current()
    return env.render()


def channel_first(frame: Any) -> np.ndarray:
    """An (H, W, 3) uint8 frame (what ``env.render()`` returns) as a (3, H, W) float32
    array (values 0..255)."""
    return np.ascontiguousarray(np.asarray(frame).transpose(2, 0, 1), dtype=np.float32)


def first_stack(frame: Any, frame_stack: int) -> np.ndarray:
    """The observation that starts an episode: its first frame, ``frame_stack`` times."""
    return np.tile(channel_first(frame), (frame_stack, 1, 1)).ravel()


def next_stack(previous: np.ndarray, frame: Any, frame_stack: int) -> np.ndarray:
    """The observation after ``previous``: its oldest frame dropped, ``frame`` added last."""
    if frame_stack == 1:
        return channel_first(frame).ravel()
    size = CHANNELS * FRAME_SIZE * FRAME_SIZE
    return np.concatenate([previous[size:], channel_first(frame).ravel()])
