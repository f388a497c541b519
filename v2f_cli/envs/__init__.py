"""Vector-reward environments: presets, vocabulary, the toy task and the stepper."""

from v2f_cli.envs.presets import EnvPreset, all_presets, get_preset
from v2f_cli.envs.vector import Episode, StepResult, VectorRewardEnv
from v2f_cli.envs.vocab import Objective, Vocabulary

__all__ = [
    "EnvPreset",
    "Episode",
    "Objective",
    "StepResult",
    "VectorRewardEnv",
    "Vocabulary",
    "all_presets",
    "get_preset",
]
