"""Pick the stepping engine: one process (``sync``) or worker processes (``subproc``).

Both give bit-identical transitions for a seed and read each other's
``get_state``, so the engine is a speed setting, not part of the experiment.
"""

from __future__ import annotations

from typing import Literal

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.vector import VectorRewardEnv

Engine = Literal["sync", "subproc"]


def make_vector_env(preset: EnvPreset, num_envs: int, engine: Engine = "sync", workers: int = 2):
    """A VectorRewardEnv, or a ShardedVectorEnv over ``workers`` processes."""
    if engine == "sync":
        return VectorRewardEnv(preset, num_envs)
    if engine == "subproc":
        from v2f_cli.envs.subproc import ShardedVectorEnv

        return ShardedVectorEnv(preset, num_envs, workers)
    raise ValueError(f"unknown engine {engine!r} (sync or subproc)")
