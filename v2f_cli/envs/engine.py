"""Pick the stepping engine: ``sync`` (one process), ``subproc`` (worker
processes) or ``envpool`` (EnvPool's native threads, for presets that have it).

``sync`` and ``subproc`` give bit-identical transitions for a seed and read
each other's checkpoints. ``envpool`` steps the same dynamics (checked step by
step against Gymnasium) with its own reset-noise stream, so its runs are
reproducible among themselves but not transition for transition equal to the
other two. ``auto`` (the default) takes envpool where the preset has it and
the installed EnvPool and mujoco are a checked pair, else sync.
"""

from __future__ import annotations

from typing import Literal

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.vector import VectorRewardEnv
from v2f_cli.errors import UserError

Engine = Literal["auto", "sync", "subproc", "envpool"]


def resolve_engine(engine: str, preset: EnvPreset) -> str:
    """The concrete engine for ``engine`` on ``preset``; a UserError if it cannot run."""
    from v2f_cli.envs.pooled import envpool_mismatch

    if engine == "auto":
        return "envpool" if preset.envpool is not None and envpool_mismatch() is None else "sync"
    if engine == "envpool":
        if preset.envpool is None:
            raise UserError(
                f"env '{preset.name}' has no EnvPool version; use --engine sync or subproc"
            )
        problem = envpool_mismatch()
        if problem is not None:
            raise UserError(problem)
    return engine


def make_vector_env(preset: EnvPreset, num_envs: int, engine: str = "sync", workers: int = 2):
    """The vector env of a concrete engine (``auto`` is resolved first)."""
    engine = resolve_engine(engine, preset)
    if engine == "sync":
        return VectorRewardEnv(preset, num_envs)
    if engine == "subproc":
        from v2f_cli.envs.subproc import ShardedVectorEnv

        return ShardedVectorEnv(preset, num_envs, workers)
    if engine == "envpool":
        from v2f_cli.envs.pooled import EnvPoolVectorEnv

        return EnvPoolVectorEnv(preset, num_envs, workers)
    raise ValueError(f"unknown engine {engine!r} (auto, sync, subproc or envpool)")
