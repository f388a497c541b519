"""Environment presets: which simulator to build and how to read its reward vector.

Presets are data. The built-in ones live as JSON files next to this module; a
user adds their own (or overrides a built-in) by putting files of the same shape
in a folder named by ``V2F_PRESETS_PATH`` (several folders separated by ``:``).

Three sources are understood:

* ``gymnasium``: a Gymnasium id whose step ``info`` carries the reward
  components under ``info_keys``; their sum is the env's scalar reward.
* ``toy``: the closed-form task in :mod:`v2f_cli.envs.toy`.
* ``mo-gymnasium``: any MO-Gymnasium id (``v2f train mo:<id>``), whose reward
  is already a vector. The scalar reward is the plain sum of the components.
"""

from __future__ import annotations

import importlib.resources
import json
import os
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from v2f_cli.envs.behaviour import BehaviourSpec
from v2f_cli.envs.vocab import Objective, Vocabulary
from v2f_cli.errors import UserError

MO_PREFIX = "mo:"
MO_INSTALL_HINT = (
    "install the 'mo' extra: pip install 'v2f[mo]' (or .venv/bin/pip install mo-gymnasium)"
)


class EnvPoolSpec(BaseModel):
    """The same task in EnvPool (the ``envpool`` engine), where it has one."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    task_id: str = Field(description="EnvPool's id of the task, e.g. Ant-v5.")
    kwargs: dict[str, Any] = Field(
        default_factory=dict, description="Passed to envpool.make; must describe the same task."
    )
    obs_dim: int | None = Field(
        default=None, gt=0, description="Keep only the leading entries of EnvPool's observation."
    )
    info_keys: list[str] | None = Field(
        default=None,
        description="EnvPool's names for info_keys, in the same order, where they differ.",
    )


#: How far from 1 a test weight's sum may be (weights written with a few decimals).
SIMPLEX_TOLERANCE = 1e-6


class FrontSpec(BaseModel):
    """How front-quality figures read this env's values (raw units, one per objective).

    Objective i is normalised to (v_i - reference_i) / span_i before the hypervolume
    (against the origin) and the expected utility are computed, so that the figures
    are comparable across runs and methods of the same env.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    reference: list[float] = Field(
        description="The hypervolume's reference point: no better than any policy scores."
    )
    span: list[float] = Field(description="The normalising range above the reference (> 0).")
    raw_reference: list[float] | None = Field(
        default=None,
        description="The reference point (raw units) of the raw hypervolume, where the "
        "literature states its figures at another point than `reference`; None: `reference`.",
    )
    test_weights: list[list[float]] | None = Field(
        default=None,
        description="The test preferences: weights on the normalised objectives, each on "
        "the simplex; None: derived from the spans (v2f_cli.report.front.front_test_weights).",
    )

    @model_validator(mode="after")
    def _weights_on_the_simplex(self) -> FrontSpec:
        if self.test_weights == []:
            raise ValueError("front.test_weights is empty; leave it out to derive them")
        for w in self.test_weights or []:
            on_simplex = all(x >= 0 for x in w) and abs(sum(w) - 1.0) <= SIMPLEX_TOLERANCE
            if not on_simplex:  # also a NaN, which compares False
                raise ValueError(f"front.test_weights {w} is not on the simplex (>= 0, sum 1)")
        return self


class EnvPreset(BaseModel):
    """How to build one environment and name its objectives."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    description: str = ""
    source: Literal["gymnasium", "toy", "mo-gymnasium"]
    gym_id: str = Field(default="", description="Gymnasium or MO-Gymnasium id.")
    info_keys: list[str] = Field(
        default_factory=list, description="Step-info keys of the reward components, in order."
    )
    kwargs: dict[str, Any] = Field(default_factory=dict, description="Passed to gym.make.")
    envpool: EnvPoolSpec | None = Field(
        default=None, description="The same task in EnvPool, for the envpool engine."
    )
    vocabulary: Vocabulary
    behaviour: BehaviourSpec | None = Field(
        default=None,
        description="How evaluation measures forward motion, and its phrases; None: only "
        "episode length and termination are measured and phrased neutrally.",
    )
    front: FrontSpec | None = Field(
        default=None,
        description="Reference point and spans of front-quality figures; None: taken from "
        "the range of the policies compared.",
    )

    @property
    def objectives(self) -> list[Objective]:
        return self.vocabulary.objectives

    @property
    def objective_names(self) -> list[str]:
        return self.vocabulary.names

    @property
    def n_objectives(self) -> int:
        return len(self.vocabulary.objectives)

    @model_validator(mode="after")
    def _front_fits(self) -> EnvPreset:
        if self.front is not None:
            n = self.n_objectives
            if len(self.front.reference) != n or len(self.front.span) != n:
                raise ValueError(f"front.reference and front.span need {n} numbers each")
            if any(len(w) != n for w in self.front.test_weights or []):
                raise ValueError(f"front.test_weights need {n} numbers each")
            if min(self.front.span) <= 0:
                raise ValueError("front.span must be positive")
        return self

    def objective_index(self, name: str) -> int:
        """Index of an objective by name or short label; a UserError lists the valid ones."""
        for i, o in enumerate(self.objectives):
            if name in (o.name, o.short):
                return i
        valid = ", ".join(self.objective_names)
        raise UserError(f"unknown objective '{name}' for env '{self.name}'; choose one of: {valid}")


def _toy_preset(name: str, n_objectives: int) -> EnvPreset:
    objectives = [
        Objective(
            name=f"target{i + 1}",
            short=f"R{i + 1}",
            phrase=f"closeness to target {i + 1}",
            direction="maximize",
        )
        for i in range(n_objectives)
    ]
    return EnvPreset(
        name=name,
        description=f"Closed-form test task: {n_objectives} conflicting targets, known CCS.",
        source="toy",
        kwargs={"n_objectives": n_objectives, "horizon": 8},
        vocabulary=Vocabulary(objectives=objectives),
    )


def _load_preset_file(path: Path) -> EnvPreset:
    try:
        return EnvPreset.model_validate(json.loads(path.read_text()))
    except (OSError, json.JSONDecodeError, ValidationError) as err:
        first = str(err).splitlines()[0]
        raise UserError(f"preset file {path} is not a valid preset: {first}") from None


@lru_cache(maxsize=8)
def _presets_for(search_path: str) -> dict[str, EnvPreset]:
    presets = {p.name: p for p in (_toy_preset("toy", 2), _toy_preset("toy3", 3))}
    builtin = importlib.resources.files("v2f_cli.envs") / "presets"
    for entry in sorted(builtin.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".json"):
            preset = EnvPreset.model_validate(json.loads(entry.read_text()))
            presets[preset.name] = preset
    for folder in filter(None, search_path.split(os.pathsep)):
        for path in sorted(Path(folder).glob("*.json")):
            preset = _load_preset_file(path)
            presets[preset.name] = preset
    return presets


def all_presets() -> dict[str, EnvPreset]:
    """Every known preset by name: simulators first, the toy tasks last."""
    presets = _presets_for(os.environ.get("V2F_PRESETS_PATH", ""))
    order = sorted(presets.values(), key=lambda p: (p.source == "toy", p.name))
    return {p.name: p for p in order}


#: Front blocks of MO-Gymnasium envs, by gym id. Without one, an env's figures are
#: normalised by the range of the policies in each table, so they compare only within it;
#: with one, the figures of every run of the env compare.
MO_FRONTS = {
    # x-velocity return 0 to 5000 and energy (control cost) return -1500 to 0 map to 0-1;
    # the raw hypervolume is at PGMORL's reference point (Xu et al. 2020), the one the
    # MORL literature quotes for this task
    "mo-halfcheetah-v5": FrontSpec(
        reference=[0.0, -1500.0], span=[5000.0, 1500.0], raw_reference=[-100.0, -6000.0]
    ),
}


def _mo_preset(gym_id: str) -> EnvPreset:
    try:
        import mo_gymnasium  # noqa: F401
    except ImportError:
        raise UserError(f"'{MO_PREFIX}{gym_id}' needs MO-Gymnasium; {MO_INSTALL_HINT}") from None
    import gymnasium as gym

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(gym_id)
    except Exception as err:  # gymnasium raises several types for unknown ids
        raise UserError(f"MO-Gymnasium cannot make '{gym_id}': {err}") from None
    n = int(env.unwrapped.reward_space.shape[0])  # type: ignore[attr-defined]  # MO-Gymnasium's
    env.close()
    objectives = [
        Objective(
            name=f"r{i + 1}", short=f"R{i + 1}", phrase=f"reward {i + 1}", direction="maximize"
        )
        for i in range(n)
    ]
    return EnvPreset(
        name=f"{MO_PREFIX}{gym_id}",
        description=f"MO-Gymnasium {gym_id}",
        source="mo-gymnasium",
        gym_id=gym_id,
        vocabulary=Vocabulary(objectives=objectives),
        front=MO_FRONTS.get(gym_id),
    )


def get_preset(name: str) -> EnvPreset:
    """Look a preset up by name; an unknown name lists the known ones."""
    if name.startswith(MO_PREFIX):
        return _mo_preset(name[len(MO_PREFIX) :])
    presets = all_presets()
    if name not in presets:
        known = ", ".join(sorted(presets))
        raise UserError(f"unknown env '{name}'; known presets: {known} (or mo:<MO-Gymnasium id>)")
    return presets[name]
