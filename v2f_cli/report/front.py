"""Front quality: the hypervolume and the expected utility of a run's evaluated policies.

Both are computed on normalised objectives, z_i = (v_i - reference_i) / span_i, with
one reference point and one span per env preset (the preset's ``front`` block, in raw
units, the same for every method), so the figures of two runs of one env compare:

* the hypervolume of the z points against the origin (:func:`v2f_cli.ccs.metrics.
  hypervolume`); a policy at or below the reference in some objective adds nothing;
* the expected utility, the mean over :data:`EU_WEIGHTS` fixed Dirichlet(1) weights of
  the best w.z among the points (:func:`v2f_cli.ccs.metrics.expected_utility`).

The hypervolume is also given in raw units (:func:`raw_hypervolume`): against the
reference point in raw units, the normalised one times the product of the spans, the
figure the MORL literature reports.

A block also sets the task's test preferences (:func:`front_test_weights`), weights on z
at which a front is set against the best policy known (:func:`utilities_at`,
:func:`utility_loss`).

A preset without a ``front`` block (the toy tasks, ``mo:`` envs other than
mo-halfcheetah-v5, and the MuJoCo presets other than ant and halfcheetah so far) takes
the reference and spans from the values compared: the component-wise minimum less 1% of
the range (1 where the range is 0), and the span up to the maximum. Such figures compare
only within one table, and the output says which was used; it has no test preferences.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel

from v2f_cli.ccs.metrics import eum_weights, expected_utility, hypervolume
from v2f_cli.envs.presets import EnvPreset, FrontSpec
from v2f_cli.number_text import general

#: The expected utility's weights: this many Dirichlet(1) simplex weights, seed EU_SEED.
EU_WEIGHTS = 100
EU_SEED = 0


class FrontScale(BaseModel):
    """How values were normalised for the figures (raw units)."""

    reference: list[float]
    span: list[float]
    source: Literal["preset", "range"]
    #: The raw hypervolume's reference point, where it is not ``reference``.
    raw_reference: list[float] | None = None


class FrontQuality(BaseModel):
    """The figures of one set of evaluated policies."""

    policies: int
    hypervolume: float
    raw_hypervolume: float
    expected_utility: float


def front_scale(preset: EnvPreset, values: np.ndarray) -> FrontScale:
    """The preset's reference and spans, or ones taken from ``values`` (n, I)."""
    if preset.front is not None:
        front = preset.front
        return FrontScale(
            reference=list(front.reference),
            span=list(front.span),
            source="preset",
            raw_reference=None if front.raw_reference is None else list(front.raw_reference),
        )
    v = np.asarray(values, dtype=float).reshape(-1, preset.n_objectives)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ref = lo - np.where(hi > lo, 0.01 * (hi - lo), 1.0)
    return FrontScale(reference=ref.tolist(), span=(hi - ref).tolist(), source="range")


def normalised(values: np.ndarray, scale: FrontScale) -> np.ndarray:
    """z = (v - reference) / span of the points ``values`` (n, I), raw units."""
    v = np.asarray(values, dtype=float).reshape(-1, len(scale.reference))
    return (v - np.asarray(scale.reference)) / np.asarray(scale.span)


def raw_hypervolume(values: np.ndarray, normalised_hypervolume: float, scale: FrontScale) -> float:
    """The hypervolume of ``values`` (n, I) in raw units: against ``raw_reference`` where
    the scale has one, else against the raw reference point, where z stretches each
    objective by 1 / span_i, so volumes shrink by the product of the spans."""
    if scale.raw_reference is not None:
        v = np.asarray(values, dtype=float).reshape(-1, len(scale.raw_reference))
        return hypervolume(v, np.asarray(scale.raw_reference))
    return float(normalised_hypervolume * np.prod(scale.span))


def front_quality(values: np.ndarray, scale: FrontScale) -> FrontQuality:
    """Hypervolume and expected utility of the points ``values`` (n, I), raw units."""
    z = normalised(values, scale)
    n = z.shape[1]
    hv = hypervolume(z, np.zeros(n))
    return FrontQuality(
        policies=len(z),
        hypervolume=hv,
        raw_hypervolume=raw_hypervolume(values, hv, scale),
        expected_utility=expected_utility(z, eum_weights(n, EU_WEIGHTS, EU_SEED)),
    )


#: Test weights of a two-objective task: evenly spaced, corners included (the env weight
#: and the 2 halfway weights would leave the ends of the one-dimensional simplex untested).
TWO_OBJECTIVE_STEPS = 5


def env_reward_weight(span: list[float]) -> np.ndarray:
    """The env reward as a weight on z, on the simplex. The env reward is the plain sum of
    the raw objectives, and sum_i v_i = sum_i reference_i + sum_i span_i z_i: on z it
    weighs each objective by its span."""
    s = np.asarray(span, dtype=float)
    return s / s.sum()


def front_test_weights(spec: FrontSpec) -> np.ndarray:
    """The task's test preferences (k, I), weights on z: the block's ``test_weights``,
    else for two objectives 5 evenly spaced weights from (0, 1) to (1, 0), else the env
    reward's weight and the I weights halfway between it and each objective's corner."""
    if spec.test_weights is not None:
        return np.asarray(spec.test_weights, dtype=float)
    n = len(spec.span)
    if n == 2:
        t = np.linspace(0.0, 1.0, TWO_OBJECTIVE_STEPS)
        return np.column_stack([t, 1.0 - t])
    env = env_reward_weight(spec.span)
    if n == 1:
        return env[None, :]
    return np.vstack([env, (env + np.eye(n)) / 2])


def utilities_at(values: np.ndarray, scale: FrontScale, weights: np.ndarray) -> np.ndarray:
    """Per weight (k,): the best w.z over the points ``values`` (n, I), raw units."""
    z = normalised(values, scale)
    return np.max(np.asarray(weights, dtype=float) @ z.T, axis=1)


def utility_loss(utilities: np.ndarray) -> np.ndarray:
    """Per set and weight (m, k): how far each set's utility (a row of ``utilities``, one
    per set of policies) falls below the best of all the sets at that weight."""
    u = np.asarray(utilities, dtype=float)
    return u.max(axis=0) - u


def scale_note(scale: FrontScale) -> str:
    """One line that says how the figures were normalised."""
    ref = ", ".join(general(x) for x in scale.reference)
    span = ", ".join(general(x) for x in scale.span)
    where = "the env preset's" if scale.source == "preset" else "the range of these policies'"
    raw_ref = scale.raw_reference or scale.reference
    raw_at = ", ".join(general(x) for x in raw_ref)
    return (
        f"front quality on objectives normalised by {where} reference ({ref}) and spans "
        f"({span}); raw hypervolume at ({raw_at}); expected utility over {EU_WEIGHTS} "
        f"Dirichlet(1) weights, seed {EU_SEED}"
    )
