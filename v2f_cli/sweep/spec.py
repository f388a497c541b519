"""What a sweep trains: envs x methods x seeds, each trial one ordinary `v2f train` run.

A sweep file is TOML::

    name = "table1"                  # optional; the file's stem otherwise
    envs = ["ant"]
    seeds = [0, 1, 2]                # or "0-2"
    steps = 1000000
    [settings]                       # shared `v2f train` settings (any TrainConfig key)
    num_envs = 8
    [[methods]]
    label = "PPO_CCS"
    algo = "ppo-ccs"
    [[methods]]
    label = "PPO (Rfor)"
    algo = "ppo"
    objective = "forward"

Every trial's settings are validated here as the TrainConfig that `v2f train`
would build, so a typo fails the whole sweep in one line before anything runs.
What needs the env itself (an objective the env does not have) is checked by
the trial, which is then recorded as failed while the others go on.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from v2f_cli.config import TrainConfig, build_config, load_config_file
from v2f_cli.errors import UserError


class MethodSpec(BaseModel):
    """One method of the sweep: a label and the `v2f train` settings that make it."""

    model_config = ConfigDict(extra="allow", frozen=True)

    label: str | None = Field(None, description="Name in tables; default: the algo and objective.")

    def settings(self) -> dict[str, Any]:
        return dict(self.model_extra or {})

    def name(self) -> str:
        if self.label:
            return self.label
        s = self.settings()
        objective = s.get("objective")
        return f"{s.get('algo', 'ppo-ccs')}" + (f":{objective}" if objective else "")


def parse_seeds(value: Any) -> list[int]:
    """``[0, 1, 2]``, ``"0-2"``, ``"0,3,5"`` or ``3`` -> a list of seeds."""
    if isinstance(value, int):
        return [value]
    if isinstance(value, list):
        return [int(v) for v in value]
    text = str(value).strip()
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"'{text}' is not a list of seeds (e.g. 0-2 or 0,1,5)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ValueError(f"seed range '{part.strip()}' runs backwards")
        seeds += range(lo, hi + 1)
    return seeds


class SweepSpec(BaseModel):
    """A whole sweep: which trials, with which settings."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("sweep", pattern=r"^[A-Za-z0-9_.-]+$")
    envs: list[str] = Field(min_length=1)
    methods: list[MethodSpec] = Field(min_length=1)
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1)
    steps: int | None = Field(None, gt=0)
    settings: dict[str, Any] = Field(default_factory=dict)

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds(cls, value: Any) -> list[int]:
        return parse_seeds(value)

    def digest(self) -> str:
        """Eight hex digits that change whenever any trial would change."""
        blob = json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:8]

    @property
    def id(self) -> str:
        return f"{self.name}-{self.digest()}"

    def trials(self) -> list[Trial]:
        out = []
        for env in self.envs:
            for method in self.methods:
                for seed in self.seeds:
                    settings = {
                        **with_config_file(self.settings),
                        **with_config_file(method.settings()),
                        "env": env,
                        "seed": seed,
                    }
                    if self.steps is not None:
                        settings["steps"] = self.steps
                    out.append(Trial(env=env, label=method.name(), seed=seed, settings=settings))
        keys = [t.key for t in out]
        if len(set(keys)) != len(keys):
            raise UserError("two methods of the sweep share a label; give each its own 'label'")
        return out


def with_config_file(settings: dict[str, Any]) -> dict[str, Any]:
    """``config = "FILE"`` (as `v2f train --config`) expands to that file's settings, which
    the others override."""
    settings = dict(settings)
    path = settings.pop("config", None)
    if path is None:
        return settings
    return {**load_config_file(Path(path)), **settings}


class Trial(BaseModel):
    """One run of the sweep."""

    model_config = ConfigDict(frozen=True)

    env: str
    label: str
    seed: int
    settings: dict[str, Any]

    @property
    def key(self) -> str:
        slug = re.sub(r"[^A-Za-z0-9]+", "-", self.label).strip("-").lower()
        return f"{self.env}.{slug}.s{self.seed}"

    def config(self) -> TrainConfig:
        return build_config(dict(self.settings))


def load_spec(path: Path) -> SweepSpec:
    """Read and validate a sweep file; the first problem is one line."""
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"no sweep file {path}") from None
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise UserError(f"sweep file {path} is not valid TOML: {err}") from None
    data.setdefault("name", path.stem)
    return validate_spec(data, f"sweep file {path}")


def validate_spec(data: dict, where: str) -> SweepSpec:
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        field = ".".join(str(p) for p in first["loc"]) or "the file"
        raise UserError(f"{where}: {field}: {first['msg']}") from None
    for trial in spec.trials():
        try:
            trial.config()
        except UserError as err:
            raise UserError(f"{where}: trial {trial.key}: {err}") from None
    return spec


def with_overrides(spec: SweepSpec, seeds: str | None, steps: int | None) -> SweepSpec:
    """``spec`` with the seeds and steps given on the command line in place of its own;
    the sweep's id follows (it digests the whole spec)."""
    data = spec.model_dump(mode="json")
    if seeds is not None:
        data["seeds"] = seeds
    if steps is not None:
        data["steps"] = steps
    return validate_spec(data, spec.name)


def spec_from_flags(
    envs: list[str],
    methods: list[str],
    seeds: str,
    steps: int | None,
    name: str | None,
    config: str | None = None,
) -> SweepSpec:
    """``--env ant --method ppo-ccs --method ppo:forward --seeds 0-2 --steps N``, and
    ``--config FILE`` as every trial's `v2f train --config`."""
    parsed = []
    for text in methods:
        algo, _, objective = text.partition(":")
        method: dict[str, Any] = {"algo": algo}
        if objective:
            method["objective"] = objective
        parsed.append(method)
    data: dict[str, Any] = {"envs": envs, "methods": parsed, "seeds": seeds}
    if config is not None:
        data["settings"] = {"config": config}
    if steps is not None:
        data["steps"] = steps
    data["name"] = name or "-".join(["sweep", *envs])
    return validate_spec(data, "sweep")


def trial_cpus(config: TrainConfig) -> int:
    """The CPUs a trial's `v2f train` keeps busy: its torch threads, and EnvPool's threads
    where it steps with EnvPool (one core steps a sync engine)."""
    from v2f_cli.envs.engine import POOLED, resolve_engine
    from v2f_cli.envs.presets import get_preset

    try:
        engine = resolve_engine(config.engine, get_preset(config.env), config.obs, config.num_envs)
    except UserError:
        engine = "sync"  # the trial itself reports what is wrong
    stepping = min(config.engine_workers, config.num_envs) if engine in POOLED else 1
    return max(1, config.torch_threads, stepping)
