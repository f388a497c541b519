"""The user's preference among objectives (``--prefer``), as weights on raw values,
and the weights single-objective PPO trains on (``--algo ppo --objective``), the same.

A preference ranks a run's CCS members to pick the reported policy, and it is the
utility explanations compare by.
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
    if is_weight_list(prefer):
        p = _numbers(prefer, "--prefer")
        if p.shape != (n,) or not np.all(np.isfinite(p)):
            raise UserError(f"--prefer needs {n} finite numbers for {preset.name}, got '{prefer}'")
        return p
    p = np.zeros(n)
    p[preset.objective_index(prefer)] = 1.0
    return p


def objective_preference(preset: EnvPreset, objective: str) -> np.ndarray:
    """What ``--algo ppo --objective`` trains on, as weights on raw values: 'env' and an
    objective name as for --prefer, or weights on the front figures' normalised
    objectives (:func:`front_weights`)."""
    if is_weight_list(objective):
        return front_weights(preset, objective)
    return preference_weights(preset, objective)


def front_weights(preset: EnvPreset, text: str) -> np.ndarray:
    """Comma-separated weights w on the objectives normalised as the front figures are,
    z_i = (v_i - reference_i) / span_i (the preset's ``front`` block), as weights on raw
    values: p_i = w_i / span_i.

    w.z = sum_i (w_i / span_i) v_i - sum_i w_i reference_i / span_i: the second term is
    the same for every policy (a constant on the episode's return, nothing per step), so
    maximising w.z is maximising p.v, and the reference drops out of training.

    Refused in one line: a wrong count, a value that is no finite number or negative,
    all zeros, or a preset with no ``front`` block (no spans to normalise by)."""
    w = _numbers(text, "--objective")
    n = preset.n_objectives
    if w.shape != (n,):
        names = ", ".join(preset.objective_names)
        raise UserError(
            f"--objective needs {n} weights for {preset.name} ({names}), got {w.size}: '{text}'"
        )
    if not np.all(np.isfinite(w)):
        raise UserError(f"--objective weights must be finite numbers, got '{text}'")
    if np.any(w < 0):
        raise UserError(f"--objective weights must not be negative, got '{text}'")
    if not np.any(w > 0):
        raise UserError(f"--objective weights are all zero: give one a positive weight, '{text}'")
    if preset.front is None:
        raise UserError(
            f"--objective weights act on objectives normalised by the preset's front block, "
            f"and {preset.name} has none: name an objective or 'env'"
        )
    return w / np.asarray(preset.front.span, dtype=float)


def is_weight_list(text: str) -> bool:
    """Whether an --objective or --prefer value gives weights rather than a name."""
    return "," in text or _is_number(text)


def _numbers(text: str, option: str) -> np.ndarray:
    try:
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise UserError(f"{option} '{text}' is not a list of numbers") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
