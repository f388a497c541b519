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

from v2f_cli.envs.behaviour import BehaviourSpec
from v2f_cli.envs.vocab import Vocabulary
from v2f_cli.explain.alternatives import (
    Alternative,
    ExplainInputError,
    default_parameters,
    find_alternatives,
    meets_target,
    tolerance,
)
from v2f_cli.explain.behaviour import (
    BehaviourSummary,
    ending_sentence,
    measured_numbers,
    motion_phrase,
    same_behaviour,
)
from v2f_cli.explain.noise import NOISE_Z, difference_noise
from v2f_cli.number_text import fixed as format_value
from v2f_cli.number_text import signed as format_signed

#: Most decimals a number is given to make a nonzero change or a utility gap visible.
MAX_DECIMALS = 12

Change = Literal["improve", "worsen", "unchanged"]


# ---------------------------------------------------------------- formatting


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


def plan_sentence(
    chosen_id: str, spec: BehaviourSpec | None, behaviour: BehaviourSummary | None
) -> str:
    """ "I plan to <what it was measured doing> (<the numbers>) by carrying out policy X.",
    then how many of its episodes ended early, if any did."""
    if behaviour is None:
        return f"I plan to carry out policy {chosen_id}."
    phrase = motion_phrase(spec, behaviour)
    numbers = measured_numbers(spec, behaviour)
    if phrase is None:
        plan = f"I plan to carry out policy {chosen_id} ({numbers})."
    else:
        plan = f"I plan to {phrase} ({numbers}) by carrying out policy {chosen_id}."
    ending = ending_sentence(spec, behaviour)
    return f"{plan} {ending}" if ending else plan


def describe_chosen(
    vocab: Vocabulary,
    chosen_values,
    chosen_id: str,
    decimals: int = 2,
    spec: BehaviourSpec | None = None,
    behaviour: BehaviourSummary | None = None,
) -> str:
    """What the agent aims for, what it was measured doing, and the chosen policy's values."""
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
    plan = plan_sentence(chosen_id, spec, behaviour)
    parts = [
        f"{o.short} is {_with_unit(format_value(v, decimals), o.unit)}"
        for o, v in zip(objs, values, strict=True)
    ]
    return f"{aim} {plan} The {join_words(parts)}."


class Noise(BaseModel):
    """How far apart two evaluations must be to tell them apart (see :mod:`.noise`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    deltas: list[float] = Field(description="NOISE_Z standard errors of each objective's delta.")
    utility: float = Field(description="The same for the utility difference.")

    def delta_within(self, j: int, delta: float) -> bool:
        return abs(delta) < self.deltas[j]

    def utility_within(self, gap: float) -> bool:
        return abs(gap) < self.utility


def describe_alternative(
    vocab: Vocabulary,
    alt: Alternative,
    chosen_values,
    chosen_utility: float,
    decimals: int = 2,
    noise: Noise | None = None,
    what_it_does: str | None = None,
) -> str:
    """Why the chosen policy and not ``alt``: gains, losses, and the utility comparison.

    ``noise`` marks the changes and the utility gap that the evaluations cannot tell
    apart, and keeps them out of any claimed trade-off; ``what_it_does`` is the
    sentence on the alternative's measured behaviour.
    """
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

    def noisy(j: int) -> bool:
        return noise is not None and noise.delta_within(j, alt.deltas[j])

    def moved(j: int) -> str:
        d = _shown_decimals(alt.deltas[j], decimals)
        value = _with_unit(format_value(alt.values[j], d), objs[j].unit)
        change = format_signed(alt.deltas[j], d)
        if noise is not None and noisy(j):
            shown = _shown_decimals(noise.deltas[j], decimals)
            change += f", within the noise of ±{format_value(noise.deltas[j], shown)}"
        return f"{objs[j].short} to {value} ({change})"

    def shorts(js: list[int]) -> str:
        return join_words([objs[j].short for j in js])

    out = []
    if improved:
        items = join_words([moved(j) for j in improved])
        out.append(f"I could improve {items} by carrying out policy {alt.id} instead.")
    else:
        out.append(f"I could carry out policy {alt.id} instead.")
    if what_it_does:
        out.append(what_it_does)
    real_gains = [j for j in improved if not noisy(j)]
    real_losses = [j for j in worsened if not noisy(j)]
    u_alt, u_mine = float(alt.utility), float(chosen_utility)
    utility_noisy = noise is not None and noise.utility_within(u_alt - u_mine)
    if worsened:
        out.append(f"However, this would worsen {join_words([moved(j) for j in worsened])}.")
    elif real_gains and not utility_noisy:
        out.append("It would worsen no objective, so it dominates my policy.")
    elif improved:
        out.append(
            "It would worsen no objective, but the evaluations cannot tell its gains from noise."
        )
    if unchanged and (improved or worsened):
        kept = [
            f"{objs[j].short} at {_with_unit(format_value(alt.values[j], decimals), objs[j].unit)}"
            for j in unchanged
        ]
        out.append(f"It would leave {join_words(kept)} unchanged.")
    elif not (improved or worsened):
        out.append("It would leave every objective unchanged.")

    d = _pair_decimals(u_alt, u_mine, decimals)
    scores = f"the alternative scores {format_value(u_alt, d)} against my {format_value(u_mine, d)}"
    tol = tolerance(max(abs(u_alt), abs(u_mine)))
    # only changes the evaluations can tell apart make a trade-off worth naming
    trade = real_gains and real_losses
    if noise is not None and utility_noisy:
        out.append(
            f"Under my preference {scores}, a gap within the evaluation noise "
            f"(±{format_value(noise.utility, _shown_decimals(noise.utility, decimals))}), so "
            "these episodes cannot tell "
            "which is better."
        )
    elif u_alt < u_mine - tol:
        if trade:
            out.append(
                f"I decided not to do that because the improvement in {shorts(real_gains)} is "
                f"not worth the deterioration in {shorts(real_losses)}: under my preference "
                f"{scores}."
            )
        else:
            out.append(f"I decided not to do that because under my preference {scores}.")
    elif u_alt > u_mine + tol:
        if trade:
            out.append(
                f"Under my preference {scores}: the improvement in {shorts(real_gains)} "
                f"outweighs the deterioration in {shorts(real_losses)}, so it would be the "
                "better choice."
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
    behaviour: BehaviourSummary | None = None
    does: str | None = Field(None, description="Its measured behaviour as a base-form phrase.")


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
    behaviour: BehaviourSummary | None = None
    does: str | None = Field(None, description="Its measured behaviour as a base-form phrase.")
    noise: Noise | None = Field(None, description="None: a policy had a single episode.")
    within_noise: list[bool] | None = Field(None, description="Per objective: |delta| < noise.")
    utility_within_noise: bool | None = None


NoAlternativeCause = Literal["step", "max_count", "max_v"]


class NoAlternative(BaseModel):
    """Why AV2f found no alternative at all."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    improving: int = Field(description="Other policies improving some objective by its step.")
    causes: dict[str, NoAlternativeCause] = Field(
        description="Per objective: 'step' (no policy improves it by its step), 'max_count' "
        "(--max-count is 0) or 'max_v' (the first target lies above --max-v)."
    )


class Explanation(BaseModel):
    """Everything ``v2f explain`` says, as data; ``sentences`` is the text, in order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    objectives: list[ObjectiveInfo]
    preference: list[float]
    chosen: ChosenInfo
    candidates: int = Field(description="How many evaluated policies were searched.")
    parameters: Parameters
    alternatives: list[ExplainedAlternative]
    no_alternative: NoAlternative | None = Field(
        None, description="Set when other policies were evaluated and none is an alternative."
    )
    noise_rule: str = Field(description="When a difference counts as within the noise.")
    sentences: list[str] = Field(description="The chosen policy's description first.")


NOISE_RULE = (
    f"a difference is within the noise when it is smaller than {NOISE_Z:g} standard errors of "
    "the difference of two means (sample standard deviation over episodes / sqrt(episodes))"
)


def no_alternative_reason(
    vocab: Vocabulary, chosen: np.ndarray, others: np.ndarray, step, cap, count
) -> tuple[NoAlternative, str]:
    """Which of the three causes kept every objective without an alternative, and the sentence.

    With no alternative found, the drop rule never ran, so for each objective either
    no other policy improves it by its step, or one does and the count cap (0) or the
    value cap (its first target above ``max_v``) stopped the search.
    """
    objs = vocab.objectives
    first = chosen + np.asarray(step, dtype=float)
    improves = np.array(
        [[bool(meets_target(v[i], first[i])) for i in range(len(objs))] for v in others]
    ).reshape(len(others), len(objs))
    causes: dict[str, NoAlternativeCause] = {}
    for i, o in enumerate(objs):
        if not improves[:, i].any():
            causes[o.name] = "step"
        elif int(count[i]) == 0:
            causes[o.name] = "max_count"
        else:
            causes[o.name] = "max_v"
    improving = int(improves.any(axis=1).sum())
    n = len(others)
    policies = "policy" if n == 1 else "policies"
    if improving == 0:
        text = (
            f"None of the {n} other evaluated {policies} improves an objective by at least its "
            "step (--delta-v), so there is no alternative to weigh against this one."
        )
        return NoAlternative(improving=0, causes=causes), text
    by_count = [objs[i].short for i, o in enumerate(objs) if causes[o.name] == "max_count"]
    by_value = [i for i, o in enumerate(objs) if causes[o.name] == "max_v"]
    parts = []
    if by_count:
        parts.append(f"--max-count is 0 for {join_words(by_count)}")
    if by_value:
        targets = join_words(
            [
                f"{objs[i].short} ({format_value(first[i], _pair_decimals(first[i], cap[i], 2))} "
                f"> {format_value(cap[i], _pair_decimals(first[i], cap[i], 2))})"
                for i in by_value
            ]
        )
        parts.append(f"the first target lies above --max-v on {targets}")
    verb = "improves" if improving == 1 else "improve"
    text = (
        f"{improving} of the {n} other evaluated {policies} {verb} an objective by at least its "
        f"step, but {join_words(parts)}, so there is no alternative to weigh against this one."
    )
    return NoAlternative(improving=improving, causes=causes), text


def _noise(alt_returns, chosen_returns, pref: np.ndarray) -> Noise | None:
    a, c = np.asarray(alt_returns, dtype=float), np.asarray(chosen_returns, dtype=float)
    deltas = difference_noise(a, c)
    utility = difference_noise(a @ pref, c @ pref)
    if deltas is None or utility is None:
        return None
    return Noise(deltas=deltas.tolist(), utility=float(utility))


def _what_it_does(
    spec: BehaviourSpec | None, alt: BehaviourSummary | None, chosen: BehaviourSummary | None
) -> str | None:
    """What the alternative was measured doing, in the chosen policy's terms."""
    if alt is None:
        return None
    parts = []
    phrase = motion_phrase(spec, alt)
    if phrase is not None:
        also = " also" if chosen is not None and same_behaviour(spec, alt, chosen) else ""
        parts.append(f"With it I would{also} {phrase} ({measured_numbers(spec, alt)}).")
    ending = ending_sentence(spec, alt)
    if ending is not None:
        parts.append(ending)
    elif chosen is not None and chosen.terminated > 0:
        parts.append("It ran every evaluation episode to the time limit.")
    return " ".join(parts) or None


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
    spec: BehaviourSpec | None = None,
    behaviours: dict[str, BehaviourSummary] | None = None,
    episode_returns: dict[str, list[list[float]]] | None = None,
) -> Explanation:
    """Explain the chosen policy against the candidates under ``preference``.

    Parameters left as ``None`` come from :func:`default_parameters`; the result
    records which. The chosen policy is recognised among the candidates by id.
    ``behaviours`` (by id) says what each policy was measured doing, phrased with
    the preset's ``spec``; ``episode_returns`` (by id, one row per episode) gives
    the noise that marks differences the evaluations cannot tell apart.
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
    behaviours = behaviours or {}
    episode_returns = episode_returns or {}

    alts = find_alternatives(
        chosen, cands, pref, step, cap, count, ids, chosen_id=chosen_id, names=vocab.names
    )
    chosen_utility = float(chosen @ pref)
    mine = behaviours.get(chosen_id)
    explained = []
    for a in alts:
        noise = None
        if a.id in episode_returns and chosen_id in episode_returns:
            noise = _noise(episode_returns[a.id], episode_returns[chosen_id], pref)
        does = _what_it_does(spec, behaviours.get(a.id), mine)
        explained.append(
            ExplainedAlternative(
                **a.model_dump(),
                sentence=describe_alternative(
                    vocab, a, chosen, chosen_utility, decimals, noise=noise, what_it_does=does
                ),
                behaviour=behaviours.get(a.id),
                does=motion_phrase(spec, behaviours[a.id]) if a.id in behaviours else None,
                noise=noise,
                within_noise=None
                if noise is None
                else [noise.delta_within(j, d) for j, d in enumerate(a.deltas)],
                utility_within_noise=None
                if noise is None
                else noise.utility_within(a.utility - chosen_utility),
            )
        )
    sentences = [describe_chosen(vocab, chosen, chosen_id, decimals, spec, mine)]
    others = np.array([v for v, cid in zip(cands, ids, strict=True) if cid != chosen_id])
    if len(others) and chosen_id in episode_returns and len(episode_returns[chosen_id]) < 2:
        sentences.append(
            "It was evaluated on one episode, so these numbers carry no measure of their "
            "noise: the differences below may be chance."
        )
    missing = None
    if len(others) == 0:
        sentences.append(
            "No other policy was evaluated, so there is no alternative to weigh against this one."
        )
    elif not explained:
        missing, text = no_alternative_reason(vocab, chosen, others, step, cap, count)
        sentences.append(text)
    sentences.extend(a.sentence for a in explained)

    return Explanation(
        objectives=[ObjectiveInfo(**o.model_dump()) for o in vocab.objectives],
        preference=pref.tolist(),
        chosen=ChosenInfo(
            id=chosen_id,
            values=chosen.tolist(),
            utility=chosen_utility,
            behaviour=mine,
            does=motion_phrase(spec, mine) if mine is not None else None,
        ),
        candidates=len(ids),
        parameters=Parameters(
            delta_v=np.asarray(step, dtype=float).tolist(),
            max_v=np.asarray(cap, dtype=float).tolist(),
            max_count=np.asarray(count).astype(int).tolist(),
            defaulted=defaulted,
        ),
        alternatives=explained,
        no_alternative=missing,
        noise_rule=NOISE_RULE,
        sentences=sentences,
    )
