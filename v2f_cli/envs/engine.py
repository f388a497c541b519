"""Pick the stepping engine: ``sync`` (one process) or ``envpool`` (EnvPool's native
threads, for presets that have it); both are a :class:`~v2f_cli.envs.interface.VectorEnv`.

``envpool`` steps the same dynamics as ``sync`` (checked step by step against
Gymnasium) with its own reset-noise stream, so its runs are reproducible among
themselves but not transition for transition equal to sync's. ``auto`` (the
default) takes envpool where the preset has it and the installed EnvPool and
mujoco are a checked pair, else sync.
"""

from __future__ import annotations

from typing import Literal

from v2f_cli.envs.interface import VectorEnv
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError

Engine = Literal["auto", "sync", "envpool"]


def resolve_engine(engine: str, preset: EnvPreset) -> str:
    """The concrete engine for ``engine`` on ``preset``; a UserError if it cannot run."""
    from v2f_cli.envs.pooled import envpool_mismatch

    if engine == "auto":
        return "envpool" if preset.envpool is not None and envpool_mismatch() is None else "sync"
    if engine == "envpool":
        if preset.envpool is None:
            raise UserError(f"env '{preset.name}' has no EnvPool version; use --engine sync")
        problem = envpool_mismatch()
        if problem is not None:
            raise UserError(problem)
    return engine


def make_vector_env(
    preset: EnvPreset, num_envs: int, engine: str = "sync", threads: int = 2
) -> VectorEnv:
    """The vector env of a concrete engine (``auto`` is resolved first)."""
    engine = resolve_engine(engine, preset)
    if engine == "sync":
        from v2f_cli.envs.vector import VectorRewardEnv

        return VectorRewardEnv(preset, num_envs)
    if engine == "envpool":
        from v2f_cli.envs.pooled import EnvPoolVectorEnv

        return EnvPoolVectorEnv(preset, num_envs, threads)
    raise ValueError(f"unknown engine {engine!r} (auto, sync or envpool)")
