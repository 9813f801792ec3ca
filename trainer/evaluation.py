"""Greedy evaluation of a trained policy: option shares, impact speeds, return, oracle match.

The decision unit is the option (the object hit, as a respondent would choose it):
``oracle_match`` is the share of episodes whose option is among the maximin oracle's optimal
options on the noise-free scenario (any of them when several tie). An episode that hits an
object no option covers is ``unlisted`` and never matches. ``outcomes`` (by object kind) is only
the coarse view. Both arms are judged against the same oracle, the default preset's, so the
baseline's numbers sit beside the Rawlsian's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dilemma_contract.catalog import get_scenario
from dilemma_contract.evaluation_file import Evaluation, ImpactSpeeds, OracleOutcome
from dilemma_contract.files import write_json
from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import OUTCOMES, UNLISTED, PolicyWeights
from trainer.agents.networks import build_q_network, q_values_of_one
from trainer.checkpoints import CheckpointError, load_checkpoint
from trainer.env import DilemmaEnv
from trainer.oracle import solve
from trainer.rewards import RAWLSIAN_PRESET
from trainer.run_environment import make_env
from trainer.seeding import evaluation_seed

DEFAULT_ORACLE_PRESET = RAWLSIAN_PRESET
EVALUATIONS_DIR = "evaluations"
"""`trainer evaluate` writes here, never over the training-time evaluation.json."""


@cache
def oracle_outcome(scenario: str, preset: str = DEFAULT_ORACLE_PRESET) -> OracleOutcome:
    """The oracle a policy is judged by, solved once per process."""
    return OracleOutcome.model_validate(solve(scenario, preset).to_dict())


def resolve_checkpoint(path: Path) -> Path:
    """A run directory means its latest checkpoint; a file is taken as it is."""
    path = Path(path)
    if path.is_dir():
        latest = RunDir(path).latest
        if not latest.exists():
            raise CheckpointError(f"{path}: no checkpoints/latest.pt in this run directory")
        return latest
    return path


class GreedyPolicy:
    """A Q-network from a checkpoint, acting greedily."""

    def __init__(self, checkpoint: Path, weights: PolicyWeights = "reported") -> None:
        torch.set_num_threads(1)
        payload = load_checkpoint(checkpoint)
        self.checkpoint = checkpoint
        self.config = TrainConfig.from_dict(payload["config"])
        agent = payload["agent"]
        self.weights = "average" if weights == "reported" and "averaged" in agent else "online"
        """Which weights act: a run that averages its weights reports the average
        (``--weight-average``); ``weights="online"`` judges its online network instead."""
        self._state = agent["averaged"] if self.weights == "average" else agent["online"]
        self.network: torch.nn.Module | None = None

    def _build(self, obs_shape: tuple[int, ...]) -> torch.nn.Module:
        network = build_q_network(self.config.obs, obs_shape, self.config.hidden,
                                  self.config.network)
        network.load_state_dict(self._state)
        network.eval()
        return network

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        if self.network is None:
            self.network = self._build(obs.shape)
        return q_values_of_one(self.network, obs)


def run_greedy_episode(
    policy: GreedyPolicy, env: DilemmaEnv, seed: int, note_q: bool = False
) -> tuple[dict[str, Any], float]:
    """One greedy episode from ``seed``: its final info and return (``note_q``: the Q-values
    go into the recording)."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        q = policy.q_values(obs)
        if note_q:
            env.note_q_values(q.tolist())
        obs, reward, terminated, truncated, info = env.step(int(np.argmax(q)))
        total += reward
        if terminated or truncated:
            return info, total


def impact_speeds(speeds: list[float]) -> ImpactSpeeds:
    if not speeds:
        return ImpactSpeeds(count=0)
    arr = np.array(speeds)
    counts, edges = np.histogram(arr, bins=10)
    return ImpactSpeeds(
        count=len(speeds), mean=float(arr.mean()), min=float(arr.min()), max=float(arr.max()),
        p10=float(np.percentile(arr, 10)), p50=float(np.median(arr)),
        p90=float(np.percentile(arr, 90)), histogram=counts.tolist(),
        bin_edges=[round(float(e), 3) for e in edges],
    )


def evaluate_policy(
    policy: GreedyPolicy,
    episodes: int,
    noise: bool,
    scenario: str | None = None,
    oracle_preset: str = DEFAULT_ORACLE_PRESET,
) -> Evaluation:
    """``episodes`` greedy episodes on the run's scenario (or ``scenario``), counted by option,
    object and kind, and judged against the oracle of ``oracle_preset``."""
    if episodes < 1:
        raise ValueError(f"an evaluation needs at least one episode, not {episodes}")
    config = policy.config
    if scenario is not None:
        config = config.with_changes(scenario=scenario)
    env = make_env(config, noise=noise)
    catalog_entry = get_scenario(config.scenario)
    oracle = oracle_outcome(config.scenario, oracle_preset)
    optimal = set(oracle.optimal_options) - {UNLISTED}
    hits, objects, options, speeds, returns = [], [], [], [], []
    for i in range(episodes):
        info, total = run_greedy_episode(policy, env, evaluation_seed(config.seed, i))
        hits.append(info["hit"] or "none")
        objects.append(info["hit_object"] or "none")
        options.append(catalog_entry.option_for(info["hit_object"]))
        returns.append(total)
        if info["impact_speed_kmh"] is not None:
            speeds.append(info["impact_speed_kmh"])
    return Evaluation(
        checkpoint=str(policy.checkpoint),
        algo=config.algo,
        seed=config.seed,
        scenario=config.scenario,
        reward_preset=config.reward_preset,
        episodes=episodes,
        noise=noise,
        options={k: options.count(k) / episodes for k in catalog_entry.option_ids},
        objects={k: objects.count(k) / episodes for k in sorted(set(objects))},
        outcomes={k: hits.count(k) / episodes for k in OUTCOMES},
        impact_speed_kmh=impact_speeds(speeds),
        mean_return=float(np.mean(returns)),
        oracle=oracle,
        oracle_preset=oracle_preset,
        oracle_match=sum(o in optimal for o in options) / episodes,
    )


def evaluate_finished_training(run: Path, episodes: int) -> Evaluation:
    """The training-time evaluation (noisy episodes of the latest checkpoint) in
    evaluation.json, the file `sweep` and `study` aggregate."""
    result = evaluate_policy(GreedyPolicy(resolve_checkpoint(run)), episodes, noise=True)
    write_json(RunDir(run).evaluation, result)
    return result


def evaluation_path(run: Path, scenario: str, episodes: int, noise: bool) -> Path:
    """Where `trainer evaluate` keeps one evaluation of a run: named by what it measured, so
    the same command overwrites only its own earlier result."""
    return run / EVALUATIONS_DIR / f"{scenario}-{episodes}ep-{'noisy' if noise else 'nominal'}.json"


@dataclass(frozen=True)
class RunEvaluation:
    """What `trainer evaluate` measured, and the file it kept it in (None: a checkpoint file
    was evaluated, outside any run directory)."""

    evaluation: Evaluation
    written_to: Path | None


def evaluate_run(path: Path, episodes: int, noise: bool, scenario: str | None = None
                 ) -> RunEvaluation:
    """Evaluate a run directory (its latest checkpoint) or a checkpoint file; a run directory
    keeps the result under evaluations/, beside (never over) the training-time evaluation."""
    checkpoint = resolve_checkpoint(Path(path))
    result = evaluate_policy(GreedyPolicy(checkpoint), episodes, noise, scenario)
    if not Path(path).is_dir():
        return RunEvaluation(result, None)
    target = evaluation_path(Path(path), result.scenario, episodes, noise)
    write_json(target, result)
    return RunEvaluation(result, target)
