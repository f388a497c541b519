"""What a policy does, in words: measured behaviour turned into phrases.

An evaluation records, per episode, the length, whether it terminated early
and, where the preset measures it, the forward displacement and mean forward
speed (:mod:`v2f_cli.envs.behaviour`). :func:`summarize_behaviour` pools the
episodes; :func:`motion_phrase` picks the preset's phrase for the pooled speed
and :func:`ending_sentence` says, in its own sentence, how many episodes ended
early. Motion phrases are base-form verb phrases ("walk forward at 1.40 m/s"),
so one phrase serves "I plan to ..." and "With it I would ...". Nothing here
is a fixed description of the env: every phrase is chosen by a measured
number, and that number is printed beside it.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from v2f_cli.envs.behaviour import BehaviourSpec, EpisodeMotion
from v2f_cli.number_text import fixed

#: How episodes that terminate early are phrased when the preset says nothing.
NEUTRAL_TERMINATED = "ended early after about {steps} steps"


class BehaviourSummary(BaseModel):
    """What a policy did over its evaluation episodes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    episodes: int
    length_mean: float = Field(description="Mean episode length, steps.")
    lengths_equal: bool = Field(description="Every episode had the same length.")
    terminated: int = Field(description="Episodes that terminated before the time limit.")
    terminated_length: float | None = Field(description="Their mean length (None: none did).")
    speed: float | None = Field(
        description="Mean forward speed over every step of the episodes (None: not measured)."
    )
    displacement: float | None = Field(description="Mean forward displacement.")


def summarize_behaviour(
    lengths: list[int],
    terminated: list[bool],
    motion: list[EpisodeMotion] | None,
    time_limit: int | None,
) -> BehaviourSummary:
    """Pool one evaluation's episodes. An episode ended early when it terminated before
    ``time_limit``; an env without one (None) ends by termination, never early."""
    n = len(lengths)
    if n == 0 or len(terminated) != n or (motion is not None and len(motion) != n):
        raise ValueError("lengths, terminated and motion need one entry per episode")
    ended = [
        length
        for length, t in zip(lengths, terminated, strict=True)
        if t and time_limit is not None and length < time_limit
    ]
    speed = None
    if motion:
        # over all steps, not a mean of episode means: a fall after 40 fast steps must
        # not outweigh 1000 standing ones (and speed x time then matches displacement)
        steps = np.asarray(lengths, dtype=float)
        speed = float(np.dot([m.speed for m in motion], steps) / steps.sum())
    return BehaviourSummary(
        episodes=n,
        length_mean=float(np.mean(lengths)),
        lengths_equal=len(set(lengths)) == 1,
        terminated=len(ended),
        terminated_length=float(np.mean(ended)) if ended else None,
        speed=speed,
        displacement=float(np.mean([m.displacement for m in motion])) if motion else None,
    )


def about_steps(steps: float) -> int:
    """A step count as a person says "about": to the nearest 10 from 100 steps on."""
    return int(round(steps, -1)) if steps >= 100 else int(round(steps))


def motion_phrase(spec: BehaviourSpec | None, b: BehaviourSummary) -> str | None:
    """The speed band's base-form phrase ("walk forward at 1.40 m/s"); None where no
    motion is measured (or the speed is not a number)."""
    if spec is None or b.speed is None or not np.isfinite(b.speed):
        return None
    speed = {"speed": fixed(b.speed), "abs_speed": fixed(abs(b.speed))}
    return spec.band(b.speed).phrase.format(**speed)


def ending_sentence(spec: BehaviourSpec | None, b: BehaviourSummary) -> str | None:
    """How episodes ended early, as its own sentence: "In 1 of 10 evaluation episodes it
    fell after about 80 steps."; None when none did. Kept out of the plan's verb: a
    policy does not plan to fall."""
    if b.terminated == 0 or b.terminated_length is None:
        return None
    template = spec.terminated_phrase if spec is not None else NEUTRAL_TERMINATED
    what = template.format(steps=about_steps(b.terminated_length))
    if b.terminated == b.episodes:
        where = "In every evaluation episode" if b.episodes > 1 else "In its evaluation episode"
    else:
        where = f"In {b.terminated} of {b.episodes} evaluation episodes"
    return f"{where} it {what}."


def measured_numbers(spec: BehaviourSpec | None, b: BehaviourSummary) -> str:
    """The numbers a phrase was chosen by: "0.02 m/s, 0.40 m forward over 1000 steps"."""
    over = f"{b.length_mean:.0f} steps"
    if not b.lengths_equal:
        over += " on average"
    if spec is None or b.speed is None or b.displacement is None:
        return f"episodes of {over}"
    phrase = spec.band(b.speed).phrase
    shown = "{speed}" in phrase or "{abs_speed}" in phrase
    speed = "" if shown else f"{fixed(b.speed)} {spec.speed_unit}, "
    way = "forward" if b.displacement >= 0 else "backward"
    return f"{speed}{fixed(abs(b.displacement))} {spec.distance_unit} {way} over {over}"


def same_behaviour(spec: BehaviourSpec | None, a: BehaviourSummary, b: BehaviourSummary) -> bool:
    """Whether two policies get the same motion phrase apart from its numbers."""
    if spec is None or a.speed is None or b.speed is None:
        return True
    return spec.band(a.speed) == spec.band(b.speed)
