"""Pick the stepping engine: ``sync`` (one process), ``envpool`` (EnvPool's native
threads, for presets that have it) or ``envpool-async`` (the same pool, its copies
stepped while Python picks the others' actions); each is a
:class:`~v2f_cli.envs.interface.VectorEnv`.

``envpool`` steps the same dynamics as ``sync`` (checked step by step against
Gymnasium) with its own reset-noise stream, so its runs are reproducible among
themselves but not transition for transition equal to sync's. ``auto`` (the
default) takes envpool-async where the preset has EnvPool, the installed EnvPool
and mujoco are a checked pair and there are 2 copies or more; envpool for one
copy; else sync. (envpool-async is 1.08-1.25x faster at the paper's shape and
learned at least as well on 3 seeds: docs/BENCHMARKS.md, docs/REPRODUCTION.md.)
"""

from __future__ import annotations

from typing import Literal

from v2f_cli.envs.interface import VectorEnv
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError

Engine = Literal["auto", "sync", "envpool", "envpool-async"]
POOLED = ("envpool", "envpool-async")


def resolve_engine(engine: str, preset: EnvPreset, obs: str = "state", num_envs: int = 2) -> str:
    """The concrete engine for ``engine`` on ``preset``; a UserError if it cannot run.
    Pixel observations are rendered by the sync engine (EnvPool does not render)."""
    from v2f_cli.envs.pooled import envpool_mismatch

    if obs == "pixels":
        if engine in POOLED:
            raise UserError("--obs pixels renders with the sync engine; use --engine sync or auto")
        return "sync"
    if engine == "auto":
        if preset.envpool is None or envpool_mismatch() is not None:
            return "sync"
        return "envpool-async" if num_envs >= 2 else "envpool"
    if engine in POOLED:
        if preset.envpool is None:
            raise UserError(f"env '{preset.name}' has no EnvPool version; use --engine sync")
        problem = envpool_mismatch()
        if problem is not None:
            raise UserError(problem)
    if engine == "envpool-async" and num_envs < 2:
        raise UserError(
            "--engine envpool-async steps some copies while the actor acts for the others; "
            "it needs --num-envs 2 or more (or use --engine envpool)"
        )
    return engine


def make_vector_env(
    preset: EnvPreset,
    num_envs: int,
    engine: str = "sync",
    threads: int = 2,
    obs: str = "state",
    frame_stack: int = 1,
) -> VectorEnv:
    """The vector env of a concrete engine (``auto`` is resolved first)."""
    engine = resolve_engine(engine, preset, obs, num_envs)
    if obs == "pixels":
        from v2f_cli.envs.vector import PixelVectorEnv

        return PixelVectorEnv(preset, num_envs, frame_stack)
    if engine == "sync":
        from v2f_cli.envs.vector import VectorRewardEnv

        return VectorRewardEnv(preset, num_envs)
    if engine == "envpool":
        from v2f_cli.envs.pooled import EnvPoolVectorEnv

        return EnvPoolVectorEnv(preset, num_envs, threads)
    if engine == "envpool-async":
        from v2f_cli.envs.pooled import PipelinedEnvPool

        return PipelinedEnvPool(preset, num_envs, threads)
    raise ValueError(f"unknown engine {engine!r} (auto, sync, envpool or envpool-async)")
