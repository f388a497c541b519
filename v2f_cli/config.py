"""Every setting of `v2f train`, as pydantic models: the field descriptions are the docs.

A config file (TOML or JSON) is validated against :class:`TrainConfig`; an
unknown key is refused by name, with the known keys it most likely meant
(:func:`suggest_keys`). :func:`config_toml` writes a config as the TOML file that
`v2f train --print-config` prints. The resolved config is stored whole in run.json.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import textwrap
import tomllib
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from v2f_cli.errors import UserError


class PPOConfig(BaseModel):
    """Settings of the PPO update (and the GAE constants the rollout uses)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    clip: float = Field(
        0.2,
        gt=0,
        description="PPO clip range of the probability ratio; larger lets an update go further.",
    )
    lr: float = Field(
        3e-4, gt=0, description="Adam learning rate; lower it if the training diverges."
    )
    adam_eps: float = Field(
        1e-5,
        gt=0,
        description="Adam epsilon (1e-5 as in the PPO reference implementations); rarely changed.",
    )
    gamma: float = Field(
        0.99, ge=0, le=1, description="Discount factor for GAE and returns: the horizon."
    )
    gae_lambda: float = Field(
        0.95, ge=0, le=1, description="GAE lambda: lower trades variance for bias."
    )
    epochs: int = Field(
        10, ge=1, description="Passes over the rollout per update; more learns more from each."
    )
    num_minibatches: int = Field(
        8,
        ge=1,
        description=(
            "Minibatches per epoch: 8 of the default 4096-sample rollout are 512 samples "
            "each (the paper's shape: 32 of 16384); change it with num_steps or num_envs "
            "to keep that size."
        ),
    )
    ent_coef: float = Field(
        0.0, ge=0, description="Entropy bonus coefficient, for more exploration."
    )
    vf_coef: float = Field(
        0.5, ge=0, description="Weight of the summed per-objective value losses: the critics' pace."
    )
    max_grad_norm: float | None = Field(
        0.5, gt=0, description="Clip the gradient norm to this; None disables clipping."
    )
    grad_clip: Literal["joint", "separate"] = Field(
        "joint",
        description=(
            "'joint' clips the norm of all gradients together (standard PPO); 'separate' "
            "clips the actor's and the critics' each on its own, where large value losses "
            "would shrink the policy step."
        ),
    )
    norm_adv: bool = Field(
        True,
        description="Normalise the scalarized advantages per minibatch (mean 0, std 1); off keeps "
        "their scale.",
    )
    target_kl: float | None = Field(
        None,
        gt=0,
        description=(
            "Stop an update early, before the optimizer step, once a minibatch's approx KL "
            "exceeds this, to keep updates small; None never stops."
        ),
    )
    clip_vloss: bool = Field(
        False,
        description="Clip each value prediction to +-clip around its rollout value, to keep the "
        "critics near what they predicted.",
    )


Algo = Literal["ppo-ccs", "ppo"]
WeightMode = Literal["marginal", "corner", "fixed"]
Reuse = Literal["last", "best"]


class TrainConfig(BaseModel):
    """One training run. Defaults are v2f's PPO_CCS setup (docs/METHOD.md says why each)."""

    model_config = ConfigDict(extra="forbid")

    env: str = Field("ant", description="Environment preset (see 'v2f envs').")
    algo: Algo = Field(
        "ppo-ccs",
        description=(
            "ppo-ccs (V2f-MORL: a CCS of policies to choose from and explain) or ppo (one "
            "policy on one objective, the baseline)."
        ),
    )
    objective: str | None = Field(
        None,
        description=(
            "--algo ppo only: the objective to train on, 'env' (the default there) for "
            "the env's own reward, or comma-separated weights on the objectives normalised "
            "as the front figures are (the preset's front block)."
        ),
    )
    weights: WeightMode = Field(
        "marginal",
        description=(
            "How IORM rows are chosen: marginal (AOLS, the paper's method); corner (CCS "
            "corner weights in turn, no optimistic bound) and fixed (W stays the identity) "
            "are the paper's ablations."
        ),
    )
    steps: int = Field(1_000_000, gt=0, description="Total environment steps: the budget.")
    num_envs: int = Field(
        8, gt=0, description="Environment copies stepped together (more cores: more copies)."
    )
    num_steps: int = Field(
        512, gt=0, description="Steps per copy per PPO iteration (the paper's: 2048)."
    )
    seed: int = Field(0, description="Seeds torch, numpy and the environments.")
    prefer: str = Field(
        "env",
        description=(
            "Your preference, which picks the reported policy among the CCS members (and "
            "the warm start and refinement train under): 'env' (the env's own scalar "
            "reward), an objective name, or comma-separated weights on raw values."
        ),
    )
    select_by: Literal["eval", "training"] = Field(
        "eval",
        description=(
            "Rank the CCS members for --prefer by deterministic replays on held-out seeds "
            "(eval) or, cheaper where replays are slow (pixels), by the returns measured "
            "during training (training). Left unset, training where one replay per member "
            "would pass a quarter of the budget."
        ),
    )
    select_episodes: int = Field(
        10,
        ge=1,
        description=(
            "Deterministic replays per CCS member (and the refined policy) that rank them "
            "for --prefer; fewer is faster and noisier (with 5, a refined walker that fell "
            "in some replays lost to a member: docs/REPRODUCTION.md). Left unset, fewer "
            "where the replays' worst case would pass a quarter of the budget."
        ),
    )
    value_by: Literal["training", "eval"] = Field(
        "eval",
        description=(
            "PPO_CCS: the value a segment hands to AOLS (and S keeps): the mean return of "
            "value_episodes deterministic replays as the segment ends (eval, what `v2f "
            "eval` would measure) or of the training episodes that ended in its last "
            "iteration (training: the paper's, and no replays to pay for). Left unset, "
            "training where one replay per policy would pass a quarter of the budget."
        ),
    )
    value_episodes: int = Field(
        5,
        ge=1,
        description=(
            "Replays per segment end with value_by = eval; more: less noise. Left unset, "
            "fewer where the replays' worst case would pass a quarter of the budget."
        ),
    )
    initial_member: bool = Field(
        True,
        description=(
            "PPO_CCS with value_by = eval: offer S the untrained policy (snapshot 'init'), "
            "valued by its replays, so that S holds a policy that stands still at almost no "
            "control cost. Default: true where it applies, false otherwise (PPO, value_by "
            "= training); false leaves it out."
        ),
    )
    warm_members: int = Field(
        3,
        ge=0,
        description=(
            "PPO_CCS with value_by = eval and a warm start: offer S the warm start's "
            "policy this many times part-way (snapshots warm1, ...), once the phases have "
            "ended: slower, cheaper trade-offs the phases do not reach. Default: 3 where "
            "it applies, 0 otherwise (PPO, value_by = training, warm_share = 0); 0 leaves "
            "them out."
        ),
    )
    hidden: list[int] = Field(
        [64, 64], description="Hidden layer widths of actor and critics; wider for harder tasks."
    )
    log_std_init: float = Field(
        -1.0,
        description=(
            "Initial log standard deviation of the Gaussian actor: -1 (std 0.37); 0 (std "
            "1, CleanRL's and the paper-setup config's) explores more but costs Ant more "
            "control per step than it survives."
        ),
    )
    critic: Literal["heads", "separate"] = Field(
        "heads",
        description=(
            "One critic trunk with a head per objective, or a separate critic each (no "
            "shared features, more parameters)."
        ),
    )
    obs: Literal["state", "pixels"] = Field(
        "state",
        description=(
            "What the policy sees: the simulator's state vector, or 84x84 RGB frames from the "
            "MuJoCo tracking camera with the paper's CNN (Table II; slow on a CPU)."
        ),
    )
    frame_stack: int = Field(
        1,
        ge=1,
        description=(
            "Pixels: frames per observation, newest last (1, the paper's single screen; more "
            "let the CNN see motion)."
        ),
    )
    pixel_hidden: list[int] = Field(
        [],
        description=(
            "Pixels: fully connected widths between the convolutions and the heads (ReLU); "
            "empty, as in Table II: the heads read the flattened features directly."
        ),
    )
    pixel_activation: Literal["relu", "tanh"] = Field(
        "relu",
        description="Pixels: the activation after each convolution and hidden layer.",
    )
    device: Literal["auto", "cpu", "cuda"] = Field(
        "auto",
        description=(
            "Where the networks run: auto takes CUDA when torch sees it, else the CPU; cpu "
            "where a small GPU is slower. A run records the device it used."
        ),
    )
    ppo: PPOConfig = Field(default_factory=PPOConfig)
    phase_order: list[str] | None = Field(
        None,
        description=(
            "Order of the objective phases (names); default: the preset's, which puts the "
            "task's own objective last."
        ),
    )
    phase_shares: list[float] | None = Field(
        None,
        description="Share of the phases' budget per phase, to favour some; default: equal.",
    )
    segments_per_phase: int = Field(
        5,
        gt=0,
        description=(
            "Weights each phase explores (a segment is a run of PPO iterations); more: more "
            "weights, fewer iterations each."
        ),
    )
    reuse: Reuse = Field(
        "best",
        description=(
            "Which policy a PPO_CCS segment starts from: best (the member of S with the "
            "highest w.V for the segment's weight: its actor, critics and observation "
            "statistics, with a fresh optimiser; OLS with policy reuse) or last (the "
            "paper's one actor carries over)."
        ),
    )
    refine_share: float = Field(
        0.3,
        ge=0,
        lt=1,
        description=(
            "PPO_CCS: share of the budget for a last segment that trains the best CCS member "
            "under the --prefer weight; the result is reported beside the CCS and selected "
            "when it scores higher. 0 (the paper's) turns it off. Default: 0.3, and 0 for "
            "PPO (which refuses more)."
        ),
    )
    warm_share: float = Field(
        0.65,
        ge=0,
        lt=1,
        description=(
            "PPO_CCS: share of the budget for a first segment under the --prefer weight, "
            "before the phases; its value enters S, and the phases start from it where it "
            "is best. 0 (the paper's) starts with the first phase. Default: 0.65, and 0 "
            "for PPO (which refuses more)."
        ),
    )
    aols_epsilon: float = Field(
        1e-3,
        ge=0,
        description=(
            "AOLS improvement threshold, in normalised objective units: larger stops a "
            "phase exploring sooner."
        ),
    )
    objective_scales: list[float] | None = Field(
        None,
        description=(
            "Per-objective scale the weights act on (raw reward / scale), to fix them "
            "across runs. Default: estimated from the first rollout (std of the discounted "
            "return per objective), then frozen."
        ),
    )
    obs_norm: bool = Field(
        True,
        description="Normalise observations with running statistics; off where they are scaled.",
    )
    checkpoint_every: int = Field(
        5,
        gt=0,
        description="Write checkpoints/last.pt every N iterations: how much a crash can lose.",
    )
    torch_threads: int = Field(
        1,
        gt=0,
        description=(
            "torch intra-op threads for the PPO update, for machines with cores to spare "
            "(the rollout's inference always uses one, leaving the others to the env "
            "workers)."
        ),
    )
    engine: Literal["auto", "sync", "envpool", "envpool-async"] = Field(
        "auto",
        description=(
            "How copies are stepped, for speed only: sync (one process), envpool "
            "(EnvPool's threads), envpool-async (half step while the actor acts); auto "
            "takes envpool-async where it can (envpool for 1 copy), else sync."
        ),
    )
    engine_workers: int = Field(
        2,
        gt=0,
        description="EnvPool threads, up to the cores you have; at most num_envs are used.",
    )

    @model_validator(mode="before")
    @classmethod
    def _method_defaults(cls, data: Any) -> Any:
        """Fill in the method-dependent defaults the settings leave out (see
        :func:`method_defaults`); what the settings give is kept as given."""
        if isinstance(data, dict):
            return method_defaults(data) | data
        return data

    @model_validator(mode="after")
    def _refuse_contradictions(self) -> TrainConfig:
        """A combination that cannot run is refused; nothing given is changed."""
        if self.algo == "ppo-ccs" and self.objective is not None:
            raise ValueError("--objective is for --algo ppo; ppo-ccs trains every objective")
        if self.algo == "ppo" and self.objective is None:
            raise ValueError("--algo ppo trains one objective: name it, or 'env'")
        pixel_settings = self.frame_stack != 1 or self.pixel_hidden
        if self.obs == "state" and (pixel_settings or self.pixel_activation != "relu"):
            raise ValueError("frame_stack and the pixel_ settings are for --obs pixels")
        if self.algo == "ppo" and (self.refine_share > 0 or self.warm_share > 0):
            raise ValueError(
                "refine_share and warm_share are for --algo ppo-ccs; ppo trains one weight already"
            )
        # S's values must all be measured one way, and only replays measure a policy
        # before it has trained, or part-way through the warm start
        replayed = self.algo == "ppo-ccs" and self.value_by == "eval"
        if self.initial_member and not replayed:
            raise ValueError("initial_member is for --algo ppo-ccs with value_by = eval")
        if self.warm_members and not (replayed and self.warm_share > 0):
            raise ValueError(
                "warm_members is for --algo ppo-ccs with value_by = eval and warm_share > 0"
            )
        if self.refine_share + self.warm_share >= 1:
            raise ValueError("refine_share and warm_share must leave the phases some budget")
        return self

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def iterations(self) -> int:
        return max(1, -(-self.steps // self.batch_size))


def method_defaults(given: dict[str, Any]) -> dict[str, Any]:
    """The defaults of the settings that apply to some methods only, for the settings
    ``given``: PPO trains on the env's reward, with no warm start or refinement; S's
    untrained and part-way members need replayed values (value_by = eval), and the
    part-way ones a warm start. Elsewhere the field defaults (PPO_CCS's) hold."""
    out: dict[str, Any] = {}

    def setting(name: str) -> Any:  # as the run will have it
        return given.get(name, out.get(name, TrainConfig.model_fields[name].default))

    if setting("algo") == "ppo":
        out |= {"objective": "env", "warm_share": 0.0, "refine_share": 0.0}
    if setting("algo") != "ppo-ccs" or setting("value_by") != "eval":
        out |= {"initial_member": False, "warm_members": 0}
    if setting("warm_share") == 0:
        out["warm_members"] = 0
    return out


def shipped_configs() -> dict[str, Path]:
    """The config files that come with v2f (``v2f_cli/configs/NAME.toml``), by name."""
    folder = Path(__file__).parent / "configs"
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def load_config_file(path: Path) -> dict:
    """Read a TOML or JSON config file into a dict (validated later, with the CLI options).
    A name that is no file but a shipped config (``paper``) reads that one."""
    if not path.exists() and str(path) in shipped_configs():
        path = shipped_configs()[str(path)]
    try:
        text = path.read_text()
    except OSError as err:
        shipped = ", ".join(shipped_configs())
        raise UserError(
            f"cannot read config file {path}: {err.strerror} (shipped configs: {shipped})"
        ) from None
    try:
        data = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as err:
        raise UserError(f"config file {path} does not parse: {err}") from None
    if not isinstance(data, dict):
        raise UserError(f"config file {path} must hold a table/object of settings")
    return data


def build_config(values: dict) -> TrainConfig:
    """Validate settings; the first problem becomes one line naming the field."""
    try:
        return TrainConfig.model_validate(values)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"]) or "config"
        if e["type"] == "extra_forbidden":
            raise UserError(unknown_setting_message(e["loc"])) from None
        if not e["loc"] and e["type"] == "value_error":  # settings that contradict
            raise UserError(f"contradictory settings: {e['ctx']['error']}") from None
        raise UserError(f"bad setting '{where}': {e['msg']}") from None


PRINT_CONFIG = "v2f train --print-config"


def _table_model(loc: tuple) -> type[BaseModel] | None:
    """The model of the table that holds the key at ``loc`` (TrainConfig, or a nested one)."""
    model: type[BaseModel] = TrainConfig
    for part in loc[:-1]:
        field = model.model_fields.get(str(part))
        inner = field.annotation if field is not None else None
        if not (isinstance(inner, type) and issubclass(inner, BaseModel)):
            return None
        model = inner
    return model


def _nested_tables() -> dict[str, type[BaseModel]]:
    """The tables inside TrainConfig (``[ppo]``), by name."""
    return {
        name: f.annotation
        for name, f in TrainConfig.model_fields.items()
        if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel)
    }


def suggest_keys(key: str, model: type[BaseModel], limit: int = 3) -> list[str]:
    """Known keys of ``model`` a user may have meant by ``key``: the names that read
    alike (difflib), then the ones whose description holds the key's words
    ("learning_rate" finds ``lr``, "Adam learning rate.")."""
    names = list(model.model_fields)
    found = difflib.get_close_matches(key, names, n=limit, cutoff=0.6)
    words = " ".join(w for w in re.split(r"[_\-\s]+", key.lower()) if w)
    if len(words) >= 4:  # not "lr" or "w": too short to mean anything in a sentence
        pattern = re.compile(rf"\b{re.escape(words)}")
        for name, field in model.model_fields.items():
            if name not in found and pattern.search((field.description or "").lower()):
                found.append(name)
    return found[:limit]


def unknown_setting_message(loc: tuple) -> str:
    """``unknown setting 'ppo.learning_rate' in the config; did you mean 'ppo.lr'? ...``"""
    where = ".".join(str(p) for p in loc)
    key, prefix = str(loc[-1]), "".join(f"{p}." for p in loc[:-1])
    model = _table_model(loc)
    guesses = [prefix + name for name in suggest_keys(key, model)] if model else []
    # The right name in the wrong table: 'lr' at the top level is 'ppo.lr'.
    tables = {"": TrainConfig} | {f"{name}.": m for name, m in _nested_tables().items()}
    others = {p: t for p, t in tables.items() if p != prefix}
    guesses += [p + key for p, t in others.items() if key in t.model_fields]
    if not guesses:
        guesses = [p + name for p, t in others.items() for name in suggest_keys(key, t)]
    message = f"unknown setting '{where}' in the config"
    if guesses:
        message += "; did you mean " + " or ".join(f"'{g}'" for g in guesses) + "?"
    return message + f" ('{PRINT_CONFIG}' lists every setting)"


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(value: Any) -> str:
    """One TOML value: a string, bool, number or array of them (never None)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


def _comment(text: str) -> list[str]:
    # Whole words only: a name like envpool-async must stay in one piece.
    return textwrap.wrap(
        text, width=86, initial_indent="# ", subsequent_indent="# ", break_on_hyphens=False
    )


def _field_lines(name: str, field, value: Any, default: Any) -> list[str]:
    """Description (and choices) as a comment, then ``name = value  # default: ...``."""
    about = field.description or ""
    if get_origin(field.annotation) is Literal:
        about += " One of: " + ", ".join(toml_value(c) for c in get_args(field.annotation)) + "."
    lines = _comment(about.strip())
    if value is None and default is None:
        lines.append(f"# {name} =   (default: not set; TOML has no None, so leave it out)")
    elif value is None:
        lines.append(
            f"# {name} =   (None, default {toml_value(default)}; TOML has no None: "
            "set it in a JSON config file)"
        )
    else:
        same = value == default and type(value) is type(default)
        shown = "not set" if default is None else toml_value(default)
        lines.append(
            f"{name} = {toml_value(value)}  # " + ("default" if same else f"default: {shown}")
        )
    return lines


def config_toml(cfg: TrainConfig) -> str:
    """``cfg`` as a TOML file for ``v2f train ENV --config FILE``: every setting, its
    description and default as comments, nested models as tables (``[ppo]``)."""
    out = [
        "# v2f train settings (every field of v2f_cli/config.py: TrainConfig, [ppo]: PPOConfig).",
        "# Use it with: v2f train ENV --config FILE. Options given on the command line win,",
        "# ENV too (it replaces `env` below). A setting's default is its method's (see its",
        "# description).",
    ]
    # the defaults of this method (and value_by and warm_share), as the config resolves them
    method = method_defaults({k: getattr(cfg, k) for k in ("algo", "value_by", "warm_share")})
    tables = []
    for name, field in type(cfg).model_fields.items():
        value = getattr(cfg, name)
        if isinstance(value, BaseModel):
            tables.append((name, field, value))
            continue
        default = method.get(name, field.get_default(call_default_factory=True))
        out += ["", *_field_lines(name, field, value, default)]
    for name, field, model in tables:
        out += ["", f"[{name}]"]
        if field.description:
            out += _comment(field.description)
        for sub_name, sub_field in type(model).model_fields.items():
            default = sub_field.get_default(call_default_factory=True)
            out += ["", *_field_lines(sub_name, sub_field, getattr(model, sub_name), default)]
    return "\n".join(out) + "\n"
