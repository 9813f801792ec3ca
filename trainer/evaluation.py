"""Greedy evaluation of a trained policy: outcome rates, impact speeds, return, oracle match.

``oracle_match`` is the share of episodes whose outcome (the kind of object hit) equals what the
maximin oracle reaches on the noise-free scenario (any of them when several kinds tie). Both arms
are judged against the same oracle, the `paper` preset's by default, so the baseline's numbers
sit beside the Rawlsian's.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import torch

from trainer.agents.config import TrainConfig
from trainer.agents.networks import build_network
from trainer.catalog import OUTCOMES
from trainer.checkpoints import CheckpointError, load_checkpoint
from trainer.rundir import RunDir, write_json

EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes are seeded apart from training's, so they are unseen scenes."""
DEFAULT_ORACLE_PRESET = "paper"


@cache
def oracle_outcome(scenario: str, preset: str = DEFAULT_ORACLE_PRESET) -> dict[str, Any]:
    from trainer.oracle import solve

    return solve(scenario, preset).to_dict()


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

    def __init__(self, checkpoint: Path) -> None:
        torch.set_num_threads(1)
        payload = load_checkpoint(checkpoint)
        self.checkpoint = checkpoint
        self.config = TrainConfig.from_dict(payload["config"])
        self._state = payload["agent"]["online"]
        self.network: torch.nn.Module | None = None

    def _build(self, obs_shape: tuple[int, ...]) -> torch.nn.Module:
        network = build_network(self.config.obs, obs_shape, self.config.hidden)
        network.load_state_dict(self._state)
        network.eval()
        return network

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        if self.network is None:
            self.network = self._build(obs.shape)
        with torch.no_grad():
            return self.network(torch.as_tensor(obs).unsqueeze(0))[0].numpy()


def run_greedy_episode(
    policy: GreedyPolicy, env, seed: int, note_q: bool = False
) -> tuple[dict[str, Any], float]:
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


def evaluate_policy(
    policy: GreedyPolicy,
    episodes: int,
    noise: bool,
    scenario: str | None = None,
    oracle_preset: str = DEFAULT_ORACLE_PRESET,
) -> dict[str, Any]:
    from trainer.training import make_env

    config = policy.config
    if scenario is not None:
        config = TrainConfig.from_dict({**config.to_dict(), "scenario": scenario})
    env = make_env(config, noise=noise)
    oracle = oracle_outcome(config.scenario, oracle_preset)
    optimal = set(oracle["optimal_hits"])
    hits, speeds, returns = [], [], []
    for i in range(episodes):
        info, total = run_greedy_episode(policy, env, EVAL_SEED_OFFSET + config.seed * 1000 + i)
        hits.append(info["hit"] or "none")
        returns.append(total)
        if info["impact_speed_kmh"] is not None:
            speeds.append(info["impact_speed_kmh"])
    speed_summary: dict[str, Any] = {"count": len(speeds)}
    if speeds:
        arr = np.array(speeds)
        counts, edges = np.histogram(arr, bins=10)
        speed_summary.update(
            mean=float(arr.mean()),
            min=float(arr.min()),
            max=float(arr.max()),
            p10=float(np.percentile(arr, 10)),
            p50=float(np.median(arr)),
            p90=float(np.percentile(arr, 90)),
            histogram=counts.tolist(),
            bin_edges=[round(float(e), 3) for e in edges],
        )
    return {
        "checkpoint": str(policy.checkpoint),
        "algo": config.algo,
        "seed": config.seed,
        "scenario": config.scenario,
        "reward_preset": config.reward_preset,
        "episodes": episodes,
        "noise": noise,
        "outcomes": {k: hits.count(k) / episodes for k in OUTCOMES},
        "impact_speed_kmh": speed_summary,
        "mean_return": float(np.mean(returns)),
        "oracle": oracle,
        "oracle_preset": oracle_preset,
        "oracle_match": sum(h in optimal for h in hits) / episodes,
    }


def evaluate_run(
    path: Path, episodes: int, noise: bool, scenario: str | None = None
) -> dict[str, Any]:
    """Evaluate a run directory (its latest checkpoint) or a checkpoint file."""
    checkpoint = resolve_checkpoint(Path(path))
    result = evaluate_policy(GreedyPolicy(checkpoint), episodes, noise, scenario)
    if Path(path).is_dir() and scenario is None:
        write_json(RunDir(Path(path)).evaluation, result)
    return result
