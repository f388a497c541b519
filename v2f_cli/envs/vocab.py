"""The words explanations use for an environment's objectives.

Every objective is a reward that v2f maximises. A person may still read it as
something to minimise (Ant's ``reward_ctrl`` is minus the control cost), so each
objective carries the phrase and the direction a person would use. This is data:
presets ship it as JSON, and a user's own preset file can add or override it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class Objective(BaseModel):
    """One objective of an environment, as a person reads it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="Identifier used on the command line, e.g. 'forward'.")
    short: str = Field(description="Short label used in tables and sentences, e.g. 'Rfor'.")
    phrase: str = Field(description="What the objective measures, e.g. 'forward reward'.")
    direction: Literal["maximize", "minimize"] = Field(
        description=(
            "How a person reads the quantity behind the reward. 'minimize' means the reward "
            "is minus a cost (a higher reward is still better)."
        )
    )
    unit: str = Field(default="", description="Unit of one episode's return, if any.")


class Vocabulary(BaseModel):
    """The objectives of one environment, in reward-vector order.

    What the agent *does* is not a fixed phrase here: explanations describe the
    behaviour evaluation measured (:mod:`v2f_cli.envs.behaviour`).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    objectives: list[Objective]

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.objectives]

    @property
    def shorts(self) -> list[str]:
        return [o.short for o in self.objectives]
