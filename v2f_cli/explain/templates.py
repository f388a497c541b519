"""The sentences of an explanation, and the same content as data (``--format json``).

The templates follow the paper's Figure 3 ("I aim to ...", "I could improve ...
However, this would worsen ... I decided not to do that because ..."), with the
rules its own examples break made into invariants:

- **Verbs follow signs.** Every value is a reward that is maximised, so
  "improve" means the value rises and "worsen" that it falls, whatever the
  objective's ``direction`` (which only says a person reads it as a cost). A
  change below a tiny relative tolerance is "unchanged". So "improve ... (-x)"
  or "worsen ... (+x)" cannot be written.
- **Numbers are the numbers.** Each value, delta and utility is printed rounded
  to ``decimals`` from the number passed in, never recomputed from other rounded
  numbers. A change that would round to zero gets more decimals until it shows
  (a sentence never says "improve Rcont to -4.00 (+0.00)"); two utilities that
  differ get more decimals until they read differently.
- **The justification is the comparison.** "Not worth it" is said only when the
  alternative's utility is really below the chosen one's. When it is not (the
  chosen policy was picked some other way, or ties), the sentence says so.

Objectives are listed in reward-vector order everywhere (the paper's figure
lists the forward reward first; a fixed order is easier to scan and to test).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from v2f_cli.envs.vocab import Vocabulary
from v2f_cli.explain.alternatives import (
    Alternative,
    ExplainInputError,
    default_parameters,
    find_alternatives,
    tolerance,
)

#: Most decimals a number is given to make a nonzero change or a utility gap visible.
MAX_DECIMALS = 12

Change = Literal["improve", "worsen", "unchanged"]


# ---------------------------------------------------------------- formatting


def format_value(x: float, decimals: int = 2) -> str:
    """``x`` rounded to ``decimals``, never ``-0.00``."""
    text = f"{float(x):.{decimals}f}"
    if text.startswith("-") and float(text) == 0:
        text = text[1:]
    return text


def format_signed(x: float, decimals: int = 2) -> str:
    """``x`` rounded to ``decimals`` with an explicit sign: ``+1.93``, ``-0.42``."""
    text = format_value(abs(float(x)), decimals)
    if float(text) == 0:
        return text
    return ("+" if x > 0 else "-") + text


def change_of(delta: float, chosen: float, value: float) -> Change:
    """Whether a delta improves, worsens, or (within a tiny tolerance) leaves an objective."""
    tol = tolerance(max(abs(chosen), abs(value)))
    if delta > tol:
        return "improve"
    if delta < -tol:
        return "worsen"
    return "unchanged"


def _shown_decimals(delta: float, decimals: int) -> int:
    """Decimals at which a nonzero ``delta`` does not print as zero."""
    d = decimals
    while d < MAX_DECIMALS and float(format_value(abs(delta), d)) == 0:
        d += 1
    return d


def _pair_decimals(a: float, b: float, decimals: int) -> int:
    """Decimals at which two different numbers print differently."""
    d = decimals
    if abs(a - b) <= tolerance(max(abs(a), abs(b))):
        return d
    while d < MAX_DECIMALS and format_value(a, d) == format_value(b, d):
        d += 1
    return d


def join_words(items: list[str]) -> str:
    """``a``; ``a and b``; ``a, b, and c``."""
    if not items:
        return ""
    if len(items) == 1:
        return items[0]
    if len(items) == 2:
        return f"{items[0]} and {items[1]}"
    return ", ".join(items[:-1]) + f", and {items[-1]}"


def _with_unit(text: str, unit: str) -> str:
    return f"{text} {unit}" if unit else text


def _check_decimals(decimals: int) -> None:
    if not isinstance(decimals, int) or not 0 <= decimals <= MAX_DECIMALS:
        raise ExplainInputError(f"decimals must be a whole number in 0..{MAX_DECIMALS}")


# ---------------------------------------------------------------- sentences


def describe_chosen(vocab: Vocabulary, chosen_values, chosen_id: str, decimals: int = 2) -> str:
    """What the agent aims for, what it does, and the chosen policy's values."""
    _check_decimals(decimals)
    objs = vocab.objectives
    values = np.asarray(chosen_values, dtype=float)
    if values.shape != (len(objs),):
        raise ExplainInputError(f"{values.size} values for {len(objs)} objectives")
    maxi = [f"the {o.phrase}" for o in objs if o.direction == "maximize"]
    mini = [f"the {o.phrase}" for o in objs if o.direction == "minimize"]
    if maxi and mini:
        aim = f"I aim to maximize {join_words(maxi)} while minimizing {join_words(mini)}."
    elif maxi:
        aim = f"I aim to maximize {join_words(maxi)}."
    else:
        aim = f"I aim to minimize {join_words(mini)}."
    plan = f"I plan to {vocab.activity} by carrying out policy {chosen_id}."
    parts = [
        f"{o.short} is {_with_unit(format_value(v, decimals), o.unit)}"
        for o, v in zip(objs, values, strict=True)
    ]
    return f"{aim} {plan} The {join_words(parts)}."


def describe_alternative(
    vocab: Vocabulary, alt: Alternative, chosen_values, chosen_utility: float, decimals: int = 2
) -> str:
    """Why the chosen policy and not ``alt``: gains, losses, and the utility comparison."""
    _check_decimals(decimals)
    objs = vocab.objectives
    chosen = np.asarray(chosen_values, dtype=float)
    if chosen.shape != (len(objs),) or len(alt.values) != len(objs) or len(alt.deltas) != len(objs):
        raise ExplainInputError("the alternative, the chosen values and the vocabulary disagree")

    changes = [change_of(alt.deltas[j], chosen[j], alt.values[j]) for j in range(len(objs))]
    first = [alt.objective] if changes[alt.objective] == "improve" else []
    improved = first + [j for j, c in enumerate(changes) if c == "improve" and j not in first]
    worsened = [j for j, c in enumerate(changes) if c == "worsen"]
    unchanged = [j for j, c in enumerate(changes) if c == "unchanged"]

    def moved(j: int) -> str:
        d = _shown_decimals(alt.deltas[j], decimals)
        value = _with_unit(format_value(alt.values[j], d), objs[j].unit)
        return f"{objs[j].short} to {value} ({format_signed(alt.deltas[j], d)})"

    def shorts(js: list[int]) -> str:
        return join_words([objs[j].short for j in js])

    out = []
    if improved:
        items = join_words([moved(j) for j in improved])
        out.append(f"I could improve {items} by carrying out policy {alt.id} instead.")
    else:
        out.append(f"I could carry out policy {alt.id} instead.")
    if worsened:
        out.append(f"However, this would worsen {join_words([moved(j) for j in worsened])}.")
    elif improved:
        out.append("It would worsen no objective, so it dominates my policy.")
    if unchanged and (improved or worsened):
        kept = [
            f"{objs[j].short} at {_with_unit(format_value(alt.values[j], decimals), objs[j].unit)}"
            for j in unchanged
        ]
        out.append(f"It would leave {join_words(kept)} unchanged.")
    elif not (improved or worsened):
        out.append("It would leave every objective unchanged.")

    u_alt, u_mine = float(alt.utility), float(chosen_utility)
    d = _pair_decimals(u_alt, u_mine, decimals)
    scores = f"the alternative scores {format_value(u_alt, d)} against my {format_value(u_mine, d)}"
    tol = tolerance(max(abs(u_alt), abs(u_mine)))
    trade = improved and worsened
    if u_alt < u_mine - tol:
        if trade:
            out.append(
                f"I decided not to do that because the improvement in {shorts(improved)} is not "
                f"worth the deterioration in {shorts(worsened)}: under my preference {scores}."
            )
        else:
            out.append(f"I decided not to do that because under my preference {scores}.")
    elif u_alt > u_mine + tol:
        if trade:
            out.append(
                f"Under my preference {scores}: the improvement in {shorts(improved)} outweighs "
                f"the deterioration in {shorts(worsened)}, so it would be the better choice."
            )
        else:
            out.append(f"Under my preference {scores}, so it would be the better choice.")
    else:
        out.append(f"Under my preference {scores}, so neither is better than the other.")
    return " ".join(out)


# ---------------------------------------------------------------- data


class ObjectiveInfo(BaseModel):
    """An objective as the explanation names it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    short: str
    phrase: str
    direction: Literal["maximize", "minimize"]
    unit: str = ""


class ChosenInfo(BaseModel):
    """The policy being explained."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str
    values: list[float]
    utility: float


class Parameters(BaseModel):
    """The AV2f parameters actually used, and which of them were defaults."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    delta_v: list[float]
    max_v: list[float]
    max_count: list[int]
    defaulted: list[Literal["delta_v", "max_v", "max_count"]] = Field(
        description="The parameters that were not given and came from default_parameters()."
    )


class ExplainedAlternative(Alternative):
    """An alternative with the sentence that explains it."""

    sentence: str


class Explanation(BaseModel):
    """Everything ``v2f explain`` says, as data; ``sentences`` is the text, in order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    objectives: list[ObjectiveInfo]
    preference: list[float]
    chosen: ChosenInfo
    candidates: int = Field(description="How many evaluated policies were searched.")
    parameters: Parameters
    alternatives: list[ExplainedAlternative]
    sentences: list[str] = Field(description="The chosen policy's description first.")


def explain(
    vocab: Vocabulary,
    chosen_id: str,
    chosen_values,
    candidates,
    ids: list[str],
    preference,
    delta_v=None,
    max_v=None,
    max_count=None,
    decimals: int = 2,
) -> Explanation:
    """Explain the chosen policy against the candidates under ``preference``.

    Parameters left as ``None`` come from :func:`default_parameters`; the result
    records which. The chosen policy is recognised among the candidates by id.
    """
    _check_decimals(decimals)
    n_obj = len(vocab.objectives)
    chosen = np.asarray(chosen_values, dtype=float)
    if chosen.shape != (n_obj,):
        raise ExplainInputError(f"{chosen.size} chosen values for {n_obj} objectives")
    cands = np.asarray(candidates, dtype=float)  # shape checked by default_parameters
    pref = np.asarray(preference, dtype=float)
    d_step, d_cap, d_count = default_parameters(chosen, cands)
    given = {"delta_v": delta_v, "max_v": max_v, "max_count": max_count}
    defaulted = [k for k, v in given.items() if v is None]
    step = d_step if delta_v is None else np.asarray(delta_v, dtype=float)
    cap = d_cap if max_v is None else np.asarray(max_v, dtype=float)
    count = d_count if max_count is None else np.asarray(max_count)

    alts = find_alternatives(
        chosen, cands, pref, step, cap, count, ids, chosen_id=chosen_id, names=vocab.names
    )
    chosen_utility = float(chosen @ pref)
    explained = [
        ExplainedAlternative(
            **a.model_dump(),
            sentence=describe_alternative(vocab, a, chosen, chosen_utility, decimals),
        )
        for a in alts
    ]
    sentences = [describe_chosen(vocab, chosen, chosen_id, decimals)]
    n_others = sum(1 for cid in ids if cid != chosen_id)
    if n_others == 0:
        sentences.append(
            "No other policy was evaluated, so there is no alternative to weigh against this one."
        )
    elif not explained:
        policies = "policy" if n_others == 1 else "policies"
        sentences.append(
            f"None of the {n_others} other evaluated {policies} improves an objective by at "
            "least its step, so there is no alternative to weigh against this one."
        )
    sentences.extend(a.sentence for a in explained)

    return Explanation(
        objectives=[ObjectiveInfo(**o.model_dump()) for o in vocab.objectives],
        preference=pref.tolist(),
        chosen=ChosenInfo(id=chosen_id, values=chosen.tolist(), utility=chosen_utility),
        candidates=len(ids),
        parameters=Parameters(
            delta_v=np.asarray(step, dtype=float).tolist(),
            max_v=np.asarray(cap, dtype=float).tolist(),
            max_count=np.asarray(count).astype(int).tolist(),
            defaulted=defaulted,
        ),
        alternatives=explained,
        sentences=sentences,
    )
