"""Front quality: the hypervolume and the expected utility of a run's evaluated policies.

Both are computed on normalised objectives, z_i = (v_i - reference_i) / span_i, with
one reference point and one span per env preset (the preset's ``front`` block, in raw
units, the same for every method), so the figures of two runs of one env compare:

* the hypervolume of the z points against the origin (:func:`v2f_cli.ccs.metrics.
  hypervolume`); a policy at or below the reference in some objective adds nothing;
* the expected utility, the mean over :data:`EU_WEIGHTS` fixed Dirichlet(1) weights of
  the best w.z among the points (:func:`v2f_cli.ccs.metrics.expected_utility`).

A preset without a ``front`` block (the toy tasks, ``mo:`` envs, and the MuJoCo presets
other than ant and halfcheetah so far) takes the reference and
spans from the values compared: the component-wise minimum less 1% of the range (1
where the range is 0), and the span up to the maximum. Such figures compare only within
one table, and the output says which was used.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel

from v2f_cli.ccs.metrics import eum_weights, expected_utility, hypervolume
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.number_text import general

#: The expected utility's weights: this many Dirichlet(1) simplex weights, seed EU_SEED.
EU_WEIGHTS = 100
EU_SEED = 0


class FrontScale(BaseModel):
    """How values were normalised for the figures (raw units)."""

    reference: list[float]
    span: list[float]
    source: Literal["preset", "range"]


class FrontQuality(BaseModel):
    """The figures of one set of evaluated policies."""

    policies: int
    hypervolume: float
    expected_utility: float


def front_scale(preset: EnvPreset, values: np.ndarray) -> FrontScale:
    """The preset's reference and spans, or ones taken from ``values`` (n, I)."""
    if preset.front is not None:
        return FrontScale(
            reference=list(preset.front.reference), span=list(preset.front.span), source="preset"
        )
    v = np.asarray(values, dtype=float).reshape(-1, preset.n_objectives)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ref = lo - np.where(hi > lo, 0.01 * (hi - lo), 1.0)
    return FrontScale(reference=ref.tolist(), span=(hi - ref).tolist(), source="range")


def front_quality(values: np.ndarray, scale: FrontScale) -> FrontQuality:
    """Hypervolume and expected utility of the points ``values`` (n, I), raw units."""
    v = np.asarray(values, dtype=float).reshape(-1, len(scale.reference))
    z = (v - np.asarray(scale.reference)) / np.asarray(scale.span)
    n = z.shape[1]
    return FrontQuality(
        policies=len(z),
        hypervolume=hypervolume(z, np.zeros(n)),
        expected_utility=expected_utility(z, eum_weights(n, EU_WEIGHTS, EU_SEED)),
    )


def scale_note(scale: FrontScale) -> str:
    """One line that says how the figures were normalised."""
    ref = ", ".join(general(x) for x in scale.reference)
    span = ", ".join(general(x) for x in scale.span)
    where = "the env preset's" if scale.source == "preset" else "the range of these policies'"
    return (
        f"front quality on objectives normalised by {where} reference ({ref}) and spans "
        f"({span}); expected utility over {EU_WEIGHTS} Dirichlet(1) weights, seed {EU_SEED}"
    )
