"""Whether ``--obs pixels`` can run here: the preset is a MuJoCo env with the tracking
camera, and a frame renders through Gymnasium's renderer (the path training takes).

:func:`require_rendering` is what training and the replays call: a UserError, in one
line that says what is missing, when either check fails.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from v2f_cli.envs.pixels import CAMERA, CHANNELS, FRAME_SIZE, configure_rendering
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.single import make_single_env
from v2f_cli.errors import UserError


def check_pixel_preset(preset: EnvPreset) -> None:
    """Pixels need a MuJoCo scene with a camera: a UserError for any other env."""
    if preset.source == "toy":
        raise UserError(
            "--obs pixels needs a MuJoCo env that renders; the toy task has no camera "
            "(use --obs state, or a MuJoCo preset such as ant)"
        )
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
