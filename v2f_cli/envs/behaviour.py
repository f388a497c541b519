"""What a robot did in an episode, measured in the env's own terms.

Returns say how much reward a policy collected; a person asks what the robot
did: did it walk, how fast, did it fall. A preset's ``behaviour`` block names the
step-``info`` keys that answer that (Gymnasium's locomotion tasks report the
forward position and velocity), and the speed bands whose phrases an
explanation may use. :class:`BehaviourMeter` reads those keys while an episode
is replayed.

Every episode also records its length and whether it ended by termination (for
the legged robots, falling) or by the time limit; that needs no preset data, so
every env has it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


class SpeedBand(BaseModel):
    """A phrase for mean forward speeds from ``at_least`` up to the next band's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    at_least: float | None = Field(
        description="Lowest mean forward speed of the band (None: no lower bound)."
    )
    phrase: str = Field(
        description="Base-form verb phrase ('walk forward at {speed} m/s'); {speed} is the "
        "signed mean speed and {abs_speed} its size, both with two decimals."
    )


class BehaviourSpec(BaseModel):
    """Which info keys measure forward motion, and how explanations phrase it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    position_key: str = Field(description="Info key of the forward (x) position, also at reset.")
    velocity_key: str = Field(description="Info key of the forward (x) velocity per step.")
    speed_unit: str = Field("m/s", description="Unit of the velocity key.")
    distance_unit: str = Field("m", description="Unit of the position key.")
    bands: list[SpeedBand] = Field(description="Speed bands by rising at_least; the first open.")
    terminated_phrase: str = Field(
        "ended early after about {steps} steps",
        description="Past-tense phrase for episodes that terminated before the time limit "
        "('fell after about {steps} steps'); {steps} is their mean length.",
    )

    @model_validator(mode="after")
    def _bands_rise(self) -> BehaviourSpec:
        if not self.bands or self.bands[0].at_least is not None:
            raise ValueError("behaviour.bands must start with a band whose at_least is null")
        lows = [b.at_least for b in self.bands[1:]]
        rising = [x for x in lows if x is not None]
        if len(rising) != len(lows) or any(
            b <= a for a, b in zip(rising, rising[1:], strict=False)
        ):
            raise ValueError("behaviour.bands after the first need rising at_least values")
        try:  # a misspelt placeholder fails here, not in the middle of an explanation
            for b in self.bands:
                b.phrase.format(speed="1.00", abs_speed="1.00")
            self.terminated_phrase.format(steps=1)
        except (KeyError, IndexError, ValueError) as err:
            raise ValueError(
                f"behaviour phrases may use {{speed}}, {{abs_speed}} and {{steps}} only: {err}"
            ) from None
        return self

    def band(self, speed: float) -> SpeedBand:
        """The band a mean forward speed falls in."""
        chosen = self.bands[0]
        for b in self.bands[1:]:
            if b.at_least is not None and speed >= b.at_least:
                chosen = b
        return chosen


class EpisodeMotion(BaseModel):
    """One episode's forward motion."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    displacement: float = Field(description="Forward position at the end minus at reset.")
    speed: float = Field(description="Mean of the forward velocity over the episode's steps.")


class BehaviourMeter:
    """Reads one episode's forward motion from the env's reset and step infos."""

    def __init__(self, spec: BehaviourSpec, env_name: str):
        self.spec = spec
        self.env_name = env_name
        self._start = 0.0
        self._velocities: list[float] = []
        self._position = 0.0

    def _read(self, info: Mapping[str, Any], key: str, when: str) -> float:
        if key not in info:
            raise ValueError(
                f"preset {self.env_name}: the {when} info has no '{key}' "
                f"(it has {', '.join(sorted(info)) or 'nothing'}); fix the preset's behaviour block"
            )
        return float(np.asarray(info[key]).reshape(-1)[0])

    def reset(self, info: Mapping[str, Any]) -> None:
        self._start = self._read(info, self.spec.position_key, "reset")
        self._position = self._start
        self._velocities = []

    def step(self, info: Mapping[str, Any]) -> None:
        self._position = self._read(info, self.spec.position_key, "step")
        self._velocities.append(self._read(info, self.spec.velocity_key, "step"))

    def result(self) -> EpisodeMotion:
        speed = float(np.mean(self._velocities)) if self._velocities else 0.0
        return EpisodeMotion(displacement=self._position - self._start, speed=speed)
