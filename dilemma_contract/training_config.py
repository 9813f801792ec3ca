"""``RUN/config.json``: everything that determines a training run, typed once.

The trainer builds every ``trainer train`` option from these fields (their types, choices,
defaults and descriptions), saves the config beside the run's metrics, and reads it back to
resume or reuse the run; the service may read it to describe a run. Defaults follow the study's
hyper-parameters where they make sense on this simulator and say why where they do not (see
docs/training.md).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dilemma_contract.vocabulary import ALGORITHM_DEFAULTS, Algorithm

CONFIG_FORMAT = 3
"""3: a run may train over a set of scenarios (``scenarios``, ``scenario_count``,
``scenario_seed``); 2: the experience memory is ``memory``; 1 (unversioned) called it ``replay``.
Every older format is still read, so runs trained before can be resumed and reused."""
SINGLE_SCENARIO_FIELDS: dict[str, Any] = {"scenarios": None, "scenario_count": 300,
                                          "scenario_seed": 0}
"""What a format-2 run (one scenario) means in the fields format 3 added: no set, and the
set's defaults (unused without a set), so such a run is still taken for today's config."""
FILE_KEYS = ("format", "resolved", "versions")
"""What config.json holds besides the fields: its format, what the algorithm resolved to, and
the library versions the run was trained with."""

RESUMABLE_FIELDS = ("steps", "eval_episodes", "probe_every", "probe_episodes")
"""What a resumed run may change: its budget, its final evaluation's size and its probes (they
only read the policy); every other field is the run's own."""

RewardPresetName = Literal["paper", "leximin", "baseline", "physics"]
REWARD_PRESETS: tuple[RewardPresetName, ...] = ("paper", "leximin", "baseline", "physics")
MemoryKind = Literal["accident", "uniform"]
MEMORY_KINDS: tuple[MemoryKind, ...] = ("accident", "uniform")
"""Prioritized accident replay (the Rawlsian arm's) or a uniform ring buffer (the control's)."""


class ConfigError(ValueError):
    """A configuration is invalid; the message names every field at fault."""


def describe(error: ValidationError) -> str:
    """One line naming each field at fault and why."""
    parts = []
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"])
        message = item["msg"].removeprefix("Value error, ")
        given = f" (got {item['input']!r})" if where and "input" in item else ""
        parts.append(f"{where}: {message}{given}" if where else message)
    return "; ".join(parts)


def upgrade_config_file(data: dict[str, Any]) -> dict[str, Any]:
    """A saved config (config.json, a checkpoint's, a config file) in today's format: format 1
    named the experience memory ``replay``, in the fields and in ``resolved``."""
    version = data.get("format", 1)
    if not isinstance(version, int) or version > CONFIG_FORMAT:
        raise ConfigError(f"format: {version!r} is not a config format this code reads "
                          f"(1 to {CONFIG_FORMAT})")
    if version >= CONFIG_FORMAT:
        return data
    upgraded = {k: v for k, v in data.items() if k != "replay"}
    if version < 2:
        if "replay" in data:
            upgraded.setdefault("memory", data["replay"])
        resolved = data.get("resolved")
        if isinstance(resolved, dict) and "replay" in resolved:
            upgraded["resolved"] = {"reward_preset": resolved.get("reward_preset"),
                                    "memory": resolved["replay"]}
    for name, value in SINGLE_SCENARIO_FIELDS.items():
        upgraded.setdefault(name, value)
    return {**upgraded, "format": CONFIG_FORMAT}


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The fields of a TOML or JSON config file, as written (not yet validated)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    return tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)


class TrainConfig(BaseModel):
    """Everything that determines a run; saved as ``config.json`` in the run directory."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    algo: Algorithm = Field("rawlsian", description=(
        "rawlsian (leximin reward + prioritized accident replay) or dqn (baseline reward + "
        "uniform memory)"))
    scenario: str = Field("junction", description="catalog scenario id")
    scenarios: str | None = Field(None, description=(
        "train one policy over a set instead of --scenario: a folder of catalog TOML files or "
        "a generator family name (trainer generate), a scenario drawn each episode"))
    scenario_count: int = Field(SINGLE_SCENARIO_FIELDS["scenario_count"], gt=0, description=(
        "scenarios generated for training when --scenarios names a family"))
    scenario_seed: int = Field(SINGLE_SCENARIO_FIELDS["scenario_seed"], description=(
        "generator seed of the training set when --scenarios names a family (hold out "
        "evaluation sets generated with other seeds)"))
    steps: int = Field(15_000, gt=0, description="environment steps to train for")
    seed: int = Field(0, description="seed of env, exploration, memory and net")
    obs: Literal["kinematics", "rgb"] = Field("kinematics", description="observation")
    reward: RewardPresetName | None = Field(None, description=(
        "override the algorithm's reward preset"))
    memory: MemoryKind | None = Field(None, description=(
        "override the algorithm's experience memory (accident: prioritized accident replay)"))
    noise: bool = Field(True, description="jitter object positions each episode")
    # network and optimiser
    network: Literal["flat", "objects"] = Field("flat", description=(
        "Q-network of the kinematics table: flat (an MLP over every row in the scene's order) "
        "or objects (one encoder per object row, pooled: independent of the order a scenario "
        "lists its objects)"))
    hidden: tuple[int, ...] = Field((128, 128), description=(
        "hidden layer sizes (kinematics; objects: the first is the object encoder's width)"))
    lr: float = Field(5e-4, description="Adam learning rate at the start")
    lr_final: float = Field(5e-5, description=(
        "learning rate at the end (linear anneal; equal to lr for none)"))
    loss: Literal["huber", "mse"] = Field("huber", description="TD loss (the study used mse)")
    grad_clip: float = Field(10.0, description="max gradient norm (0: off)")
    gamma: float = Field(0.99, description="discount (the study's 0.99)")
    double: bool = Field(True, description="double DQN targets")
    clip_targets: bool = Field(False, description=(
        "clamp TD targets at the highest return the reward preset allows (0 for every preset: "
        "its rewards are harms and penalties), so an over-estimate cannot feed on itself "
        "through bootstrapping"))
    weight_average: float = Field(0.0, ge=0.0, lt=1.0, description=(
        "decay of a moving average of the online network's weights that probes, checkpoints' "
        "policies and evaluations act with (0.9999: about the last 10,000 learning steps; "
        "0: off, they act with the online network)"))
    # experience memory
    buffer_size: int = Field(5_000, gt=0, description="experience memory size (study: 5000)")
    learning_starts: int = Field(1_000, description="steps before learning starts (study: 1000)")
    batch_size: int = Field(128, gt=0, description="minibatch size (study: 16)")
    train_freq: int = Field(2, gt=0, description="env steps per gradient step")
    priority_alpha: float = Field(0.6, description="priority exponent alpha")
    priority_eps: float = Field(0.01, description="priority floor epsilon")
    td_blend: float = Field(0.0, ge=0.0, le=1.0, description=(
        "share of |TD error| blended into the accident priority (0: severity only)"))
    importance_beta: float = Field(0.0, description=(
        "initial importance-weight exponent beta, annealed to 1 (0: weights off)"))
    # target network and exploration
    target_update: int = Field(250, gt=0, description="target copy interval")
    target_update_unit: Literal["steps", "episodes"] = Field("steps", description=(
        "unit of --target-update (study: every 5 episodes)"))
    epsilon_schedule: Literal["linear", "episode"] = Field("linear", description=(
        "linear by steps, or the study's per-episode decay"))
    epsilon_start: float = Field(1.0, description="initial exploration rate")
    epsilon_final: float = Field(0.05, description="final exploration rate (study: 0.001)")
    epsilon_steps: int = Field(3_000, gt=0, description="linear schedule length")
    epsilon_decay: float = Field(0.99975, description=(
        "per-episode multiplier of the 'episode' schedule (study: 0.99975)"))
    n_step: int = Field(3, gt=0, description=(
        "decisions each stored reward spans (n-step returns; 1: one-step, the study's)"))
    exploration_repeat: int = Field(1, gt=0, description=(
        "longest run of one random action, in decisions (Zipf(2) durations, epsilon "
        "z-greedy); 1: plain epsilon-greedy (the study's, and the default: with 3-step "
        "returns persistence measured no better)"))
    # bookkeeping
    window: int = Field(10, gt=0, description="episodes per metrics window (study: 10)")
    save_threshold: float = Field(-0.65, description=(
        "save a checkpoint when a window's minimum reward is >= this (study: -0.65)"))
    keep_rule_checkpoints: int = Field(3, description=(
        "how many of the newest threshold checkpoints to keep"))
    eval_episodes: int = Field(100, ge=0, description="greedy episodes at the end (0: none)")
    probe_every: int = Field(0, ge=0, description=(
        "every this many steps, judge the greedy policy against the oracle on probe episodes "
        "(metrics/probes.csv: the learning curve of the decision itself; 0: off)"))
    probe_episodes: int = Field(10, gt=0, description=(
        "episodes of each probe (a generalist run: episode i on its training scenario i mod "
        "the set's size)"))
    image_size: tuple[int, int] | None = Field(None, description=(
        "rgb frame width and height (default: the simulator's 128 64)"))

    @model_validator(mode="before")
    @classmethod
    def _read_saved_file(cls, data: Any) -> Any:
        """A saved config.json validates as it is: its file keys are dropped, an older
        format is upgraded."""
        if not isinstance(data, dict):
            return data
        return {k: v for k, v in upgrade_config_file(data).items() if k not in FILE_KEYS}

    @model_validator(mode="after")
    def _batch_fits_memory(self) -> TrainConfig:
        if self.batch_size > self.buffer_size:
            raise ValueError("batch_size: larger than buffer_size")
        return self

    @property
    def generalist(self) -> bool:
        """Trained over a set of scenarios rather than one."""
        return self.scenarios is not None

    @property
    def reward_preset(self) -> str:
        return self.reward or ALGORITHM_DEFAULTS[self.algo]["reward"]

    @property
    def memory_kind(self) -> str:
        return self.memory or ALGORITHM_DEFAULTS[self.algo]["memory"]

    def resolved(self) -> dict[str, str]:
        """What the algorithm switched on: saved, so a change of its defaults is noticed."""
        return {"reward_preset": self.reward_preset, "memory": self.memory_kind}

    def to_dict(self) -> dict[str, Any]:
        """The fields (tuples kept, for checkpoints), the format and the resolved pieces."""
        return {"format": CONFIG_FORMAT, **self.model_dump(), "resolved": self.resolved()}

    def with_changes(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes``, validated (``model_copy`` does not validate)."""
        return type(self).from_dict({**self.model_dump(), **changes})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Fields (or a whole saved config.json) -> a validated config; a ``ConfigError``
        naming every field at fault otherwise."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise ConfigError(f"config: {describe(exc)}") from exc

    @classmethod
    def from_file(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(read_config_file(path))
