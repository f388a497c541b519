"""The user's preference among objectives (``--prefer``), as weights on raw values.

It ranks a run's CCS members to pick the reported policy, and it is the utility
explanations compare by.
"""

from __future__ import annotations

import numpy as np

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError


def preference_weights(preset: EnvPreset, prefer: str) -> np.ndarray:
    """Weights on raw objective values: 'env' (the scalar reward = the plain sum),
    an objective name, or comma-separated numbers."""
    n = preset.n_objectives
    if prefer == "env":
        return np.ones(n)
    if "," in prefer or _is_number(prefer):
        try:
            p = np.array([float(x) for x in prefer.split(",")])
        except ValueError:
            raise UserError(f"--prefer '{prefer}' is not a list of numbers") from None
        if p.shape != (n,) or not np.all(np.isfinite(p)):
            raise UserError(f"--prefer needs {n} finite numbers for {preset.name}, got '{prefer}'")
        return p
    p = np.zeros(n)
    p[preset.objective_index(prefer)] = 1.0
    return p


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
