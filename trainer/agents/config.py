"""One typed configuration for a training run; every field is also a ``trainer train`` option.

Defaults follow the study's hyper-parameters where they make sense on this simulator and say
why where they do not (see docs/training.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

ALGORITHMS: dict[str, dict[str, str]] = {
    "rawlsian": {"reward": "leximin", "replay": "accident"},
    "dqn": {"reward": "baseline", "replay": "uniform"},
}
"""The study's two arms: what each algorithm name switches on."""


@dataclass
class TrainConfig:
    """Everything that determines a run; saved as ``config.json`` in the run directory."""

    algo: str = field(default="rawlsian", metadata={
        "help": "rawlsian (leximin reward + prioritized accident replay) or dqn (baseline reward "
                "+ uniform replay)", "choices": tuple(ALGORITHMS)})
    scenario: str = field(default="junction", metadata={"help": "catalog scenario id"})
    steps: int = field(default=15_000, metadata={"help": "environment steps to train for"})
    seed: int = field(default=0, metadata={"help": "seed of env, exploration, replay and net"})
    obs: Literal["kinematics", "rgb"] = field(default="kinematics", metadata={
        "help": "observation", "choices": ("kinematics", "rgb")})
    reward: str | None = field(default=None, metadata={
        "help": "override the algorithm's reward preset (paper, leximin, baseline, physics)"})
    replay: str | None = field(default=None, metadata={
        "help": "override the algorithm's replay (accident or uniform)"})
    noise: bool = field(default=True, metadata={"help": "jitter object positions each episode"})
    # network and optimiser
    hidden: tuple[int, ...] = field(default=(128, 128), metadata={
        "help": "MLP hidden layer sizes (kinematics)"})
    lr: float = field(default=5e-4, metadata={"help": "Adam learning rate at the start"})
    lr_final: float = field(default=5e-5, metadata={
        "help": "learning rate at the end (linear anneal; equal to lr for none)"})
    loss: Literal["huber", "mse"] = field(default="huber", metadata={
        "help": "TD loss (the study used mse)", "choices": ("huber", "mse")})
    grad_clip: float = field(default=10.0, metadata={"help": "max gradient norm (0: off)"})
    gamma: float = field(default=0.99, metadata={"help": "discount (the study's 0.99)"})
    double: bool = field(default=True, metadata={"help": "double DQN targets"})
    # replay
    buffer_size: int = field(default=5_000, metadata={"help": "replay memory (study: 5000)"})
    learning_starts: int = field(default=1_000, metadata={
        "help": "steps before learning starts (study: 1000)"})
    batch_size: int = field(default=128, metadata={"help": "minibatch size (study: 16)"})
    train_freq: int = field(default=2, metadata={"help": "env steps per gradient step"})
    priority_alpha: float = field(default=0.6, metadata={"help": "priority exponent alpha"})
    priority_eps: float = field(default=0.01, metadata={"help": "priority floor epsilon"})
    td_blend: float = field(default=0.0, metadata={
        "help": "share of |TD error| blended into the accident priority (0: severity only)"})
    importance_beta: float = field(default=0.0, metadata={
        "help": "initial importance-weight exponent beta, annealed to 1 (0: weights off)"})
    # target network and exploration
    target_update: int = field(default=250, metadata={"help": "target copy interval"})
    target_update_unit: Literal["steps", "episodes"] = field(default="steps", metadata={
        "help": "unit of --target-update (study: every 5 episodes)",
        "choices": ("steps", "episodes")})
    epsilon_schedule: Literal["linear", "episode"] = field(default="linear", metadata={
        "help": "linear by steps, or the study's per-episode decay",
        "choices": ("linear", "episode")})
    epsilon_start: float = field(default=1.0, metadata={"help": "initial exploration rate"})
    epsilon_final: float = field(default=0.05, metadata={
        "help": "final exploration rate (study: 0.001)"})
    epsilon_steps: int = field(default=3_000, metadata={"help": "linear schedule length"})
    epsilon_decay: float = field(default=0.99975, metadata={
        "help": "per-episode multiplier of the 'episode' schedule (study: 0.99975)"})
    n_step: int = field(default=3, metadata={
        "help": "decisions each stored reward spans (n-step returns; 1: one-step, the study's)"})
    exploration_repeat: int = field(default=1, metadata={
        "help": "longest run of one random action, in decisions (Zipf(2) durations, "
                "epsilon z-greedy); 1: plain epsilon-greedy (the study's, and the default: "
                "with 3-step returns persistence measured no better)"})
    # bookkeeping
    window: int = field(default=10, metadata={"help": "episodes per metrics window (study: 10)"})
    save_threshold: float = field(default=-0.65, metadata={
        "help": "save a checkpoint when a window's minimum reward is >= this (study: -0.65)"})
    keep_rule_checkpoints: int = field(default=3, metadata={
        "help": "how many of the newest threshold checkpoints to keep"})
    eval_episodes: int = field(default=100, metadata={"help": "greedy episodes at the end"})
    image_size: tuple[int, int] | None = field(default=None, metadata={
        "help": "rgb frame WIDTH HEIGHT (default: the simulator's 128 64)"})

    @property
    def reward_preset(self) -> str:
        return self.reward or ALGORITHMS[self.algo]["reward"]

    @property
    def replay_kind(self) -> str:
        return self.replay or ALGORITHMS[self.algo]["replay"]

    def validate(self) -> TrainConfig:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo: {self.algo!r} is not one of {', '.join(ALGORITHMS)}")
        if self.replay_kind not in ("accident", "uniform"):
            raise ValueError(f"replay: {self.replay_kind!r} is not accident or uniform")
        for name in ("steps", "buffer_size", "batch_size", "train_freq", "target_update",
                     "window", "epsilon_steps", "exploration_repeat", "n_step"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}: must be positive, got {getattr(self, name)}")
        if not 0.0 <= self.td_blend <= 1.0:
            raise ValueError(f"td_blend: must be within [0, 1], got {self.td_blend}")
        if self.batch_size > self.buffer_size:
            raise ValueError("batch_size: larger than buffer_size")
        return self

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["resolved"] = {"reward_preset": self.reward_preset, "replay": self.replay_kind}
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known) - {"resolved"})
        if unknown:
            raise ValueError(f"config: unknown field(s) {', '.join(unknown)}")
        values = {}
        for name, value in data.items():
            if name == "resolved":
                continue
            if isinstance(value, list):
                value = tuple(value)
            values[name] = value
        return cls(**values).validate()

    @classmethod
    def from_file(cls, path: str | Path) -> TrainConfig:
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        return cls.from_dict(data)


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One ``--kebab-case`` option per config field; unset options keep file/default values."""
    for f in fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        help_text = f.metadata.get("help", "")
        kwargs: dict[str, Any] = {"dest": f.name, "default": argparse.SUPPRESS,
                                  "help": f"{help_text} (default: {f.default})"}
        if "choices" in f.metadata:
            kwargs["choices"] = f.metadata["choices"]
        if f.type in ("bool",):
            kwargs["action"] = argparse.BooleanOptionalAction
        elif f.name in ("hidden",):
            kwargs.update(type=int, nargs="+")
        elif f.name == "image_size":
            kwargs.update(type=int, nargs=2, metavar=("WIDTH", "HEIGHT"))
        elif f.type in ("int",):
            kwargs["type"] = int
        elif f.type in ("float",):
            kwargs["type"] = float
        parser.add_argument(flag, **kwargs)


def config_from_args(args: argparse.Namespace, base: TrainConfig | None = None) -> TrainConfig:
    """The base config (file or defaults) overridden by every option given on the command line."""
    data = dataclasses.asdict(base or TrainConfig())
    for f in fields(TrainConfig):
        if hasattr(args, f.name):
            value = getattr(args, f.name)
            data[f.name] = tuple(value) if isinstance(value, list) else value
    return TrainConfig.from_dict(data)
