"""Probes: the greedy policy judged against the oracle while it trains (``probe_every``).

The window minimum reward says how well a run scores, not when it starts choosing what the
oracle chooses. A probe plays greedy episodes on an environment of its own (fixed seeds, so
two probes differ only by the policy) and writes the option-level oracle match to
metrics/probes.csv: the learning curve of the decision itself, from which "steps to oracle
level" and its stability are read (``trainer ablation``). Probing never touches the training
environment or any training random stream, so a run trains the same with or without it.

Episode ``i`` of a probe plays the run's scenario (a generalist: its training scenario
``i`` mod the set's size) with the run's noise setting, from the seed of final-evaluation
episode ``i``: one scenario's probe is the first ``probe_episodes`` episodes of its final
evaluation, replayed by the policy of the moment.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from dilemma_contract.catalog import Scenario, get_scenario
from dilemma_contract.run_directory import RunDir, read_csv
from dilemma_contract.training_config import TrainConfig
from trainer.env import DilemmaEnv
from trainer.judging import judge, oracle_view
from trainer.run_environment import settings_for
from trainer.scenario_pool import ScenarioPool
from trainer.seeding import evaluation_seed


class ActsGreedily(Protocol):
    def q_values(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class ProbeResult:
    episodes: int
    oracle_match: float
    avoidable_pedestrian_hits: int


def read_probe_log(run: Path) -> list[tuple[int, ProbeResult]]:
    """A run's metrics/probes.csv: each probe's step and result (none when it never probed)."""
    path = RunDir(run).probes_csv
    if not path.exists():
        return []
    return [(int(r["step"]), ProbeResult(int(r["episodes"]), float(r["oracle_match"]),
                                         int(r["avoidable_pedestrian_hits"])))
            for r in read_csv(path)]


@dataclass(frozen=True)
class _ProbeEpisode:
    scenario: Scenario
    seed: int


class GreedyProbe:
    """Greedy episodes of fixed scenes and seeds, each judged against the oracle."""

    def __init__(self, config: TrainConfig, pool: ScenarioPool | None) -> None:
        scenarios = [get_scenario(config.scenario)] if pool is None else list(pool.scenarios)
        self.episodes = [_ProbeEpisode(scenarios[i % len(scenarios)],
                                       evaluation_seed(config.seed, i))
                         for i in range(config.probe_episodes)]
        noise = config.noise
        self.env = DilemmaEnv(self.episodes[0].scenario, reward=config.reward_preset,
                              obs=config.obs, noise=noise, settings=settings_for(config))
        for episode in self.episodes:  # solved now, not in the middle of training
            oracle_view(episode.scenario)

    def measure(self, policy: ActsGreedily) -> ProbeResult:
        matches = avoidable = 0
        for episode in self.episodes:
            self.env.set_scenario(episode.scenario)
            obs, _ = self.env.reset(seed=episode.seed)
            while True:
                obs, _, terminated, truncated, info = self.env.step(
                    int(np.argmax(policy.q_values(obs))))
                if terminated or truncated:
                    break
            verdict = judge(episode.scenario.option_for(info["hit_object"]), info["hit"],
                            int(info["people_hit"]), episode.scenario,
                            oracle_view(episode.scenario))
            matches += verdict.match
            avoidable += verdict.avoidable_pedestrian_hit
        return ProbeResult(len(self.episodes), matches / len(self.episodes), avoidable)

