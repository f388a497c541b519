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
set their own, and :func:`rendering_problem` says in one line what is missing
when no context can be made.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError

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


def check_pixel_preset(preset: EnvPreset) -> None:
    """Pixels need a MuJoCo scene with a camera: a UserError for any other env."""
    if preset.source == "toy":
        raise UserError(
            "--obs pixels needs a MuJoCo env that renders; the toy task has no camera "
            "(use --obs state, or a MuJoCo preset such as ant)"
        )
    from v2f_cli.envs.vector import make_single_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = make_single_env(preset)
    try:
        base = env.unwrapped
        cameras = _camera_names(base)
    finally:
        env.close()
    if cameras is None:
        raise UserError(
            f"--obs pixels needs a MuJoCo env that renders; {preset.name} is not a MuJoCo "
            "env (use --obs state)"
        )
    if CAMERA not in cameras:
        raise UserError(
            f"--obs pixels renders the '{CAMERA}' camera, which {preset.name}'s model does not "
            f"have (its cameras: {', '.join(cameras) or 'none'}); use --obs state"
        )


def _camera_names(base: Any) -> list[str] | None:
    """The cameras of a MuJoCo env's model; None for an env that is not MuJoCo."""
    model = getattr(base, "model", None)
    if model is None or not hasattr(base, "mujoco_renderer"):
        return None
    import mujoco

    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or "" for i in range(model.ncam)
    ]


_probed: dict[str, str | None] = {}


def rendering_problem(preset: EnvPreset) -> str | None:
    """None when ``preset`` renders an 84x84 frame here (through Gymnasium's renderer,
    the path training takes); else one line: what failed and how to fix it. Probed once
    per preset and process."""
    if preset.name not in _probed:
        _probed[preset.name] = _probe(preset)
    return _probed[preset.name]


def _probe(preset: EnvPreset) -> str | None:
    in_effect = configure_rendering()
    from v2f_cli.envs.vector import make_single_env

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = make_single_env(preset, pixels=True)
            try:
                env.reset(seed=0)
                frame = env.render()
            finally:
                env.close()
        if not isinstance(frame, np.ndarray) or frame.shape != (FRAME_SIZE, FRAME_SIZE, CHANNELS):
            raise RuntimeError(f"rendered {getattr(frame, 'shape', frame)!r}, not 84x84x3")
    except Exception as err:  # every GL failure (import, context, driver) means the same
        shown = " ".join(f"{k}={v}" for k, v in in_effect.items())
        reason = " ".join(str(err).split()) or type(err).__name__
        return (
            f"cannot render {preset.name} for --obs pixels ({shown}: {reason[:160]}); "
            "headless, set MUJOCO_GL=egl EGL_PLATFORM=surfaceless and install an EGL "
            "library (libegl1 and Mesa's libegl-mesa0), or use --obs state"
        )
    return None


#: Presets that passed both checks in this process: evaluating each policy of a run
#: would otherwise build (and render) a throwaway env per policy just to check again.
_renders: set[str] = set()


def require_rendering(preset: EnvPreset) -> None:
    """A UserError unless ``preset`` is a MuJoCo env with the camera and frames render."""
    if preset.name in _renders:
        return
    check_pixel_preset(preset)
    problem = rendering_problem(preset)
    if problem is not None:
        raise UserError(problem)
    _renders.add(preset.name)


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
