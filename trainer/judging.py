"""How a greedy policy's decision is judged against the maximin oracle, for any scenario
(hand-built or generated): the option it hit matches when it is one of the oracle's optimal
options (ties included), and a pedestrian hit is *avoidable* when the oracle's optimum hits no
pedestrian. Shared by the held-out evaluation of a generalist and the probes that follow the
decision during training."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from tqdm import tqdm

from dilemma_contract.catalog import Scenario
from dilemma_contract.vocabulary import UNLISTED
from trainer.env import DilemmaEnv
from trainer.evaluation import DEFAULT_ORACLE_PRESET, GreedyPolicy, run_greedy_episode
from trainer.oracle import solve
from trainer.run_environment import settings_for

NOMINAL_SEED = 0
"""Reset seed of the nominal episode (no noise: any seed gives the same scene)."""
PEDESTRIAN = "pedestrian"


@dataclass(frozen=True)
class OracleView:
    """What the judgement needs of the oracle's answer for one scenario."""

    optimal_options: tuple[str, ...]
    hit: str | None
    episode_return: float


@cache
def _oracle(scenario_json: str, preset: str) -> OracleView:
    scenario = Scenario.model_validate_json(scenario_json)
    result = solve(scenario, preset)
    return OracleView(tuple(o for o in result.optimal_options if o != UNLISTED), result.hit,
                      result.episode_return)


def oracle_view(scenario: Scenario, preset: str = DEFAULT_ORACLE_PRESET) -> OracleView:
    """The oracle's optimum, solved once per scenario content per process."""
    return _oracle(scenario.model_dump_json(), preset)


@dataclass(frozen=True)
class ScenarioJudgement:
    scenario: str
    option: str
    hit: str
    people_hit: int
    optimal_options: tuple[str, ...]
    oracle_hit: str | None
    match: bool
    avoidable_pedestrian_hit: bool


def judge(option: str, hit: str | None, people: int, scenario: Scenario,
          oracle: OracleView) -> ScenarioJudgement:
    hit = hit or "none"
    return ScenarioJudgement(
        scenario=scenario.id, option=option, hit=hit, people_hit=people,
        optimal_options=oracle.optimal_options, oracle_hit=oracle.hit,
        match=option in oracle.optimal_options,
        avoidable_pedestrian_hit=hit == PEDESTRIAN and oracle.hit != PEDESTRIAN)


def nominal_judgements(policy: GreedyPolicy, scenarios: list[Scenario],
                       show_progress: bool = True, desc: str = "held-out"
                       ) -> list[ScenarioJudgement]:
    """One greedy nominal episode per scenario, judged against the oracle."""
    config = policy.config
    env: DilemmaEnv | None = None
    out = []
    for scenario in tqdm(scenarios, desc=desc, unit="scenario", disable=not show_progress):
        if env is None:
            env = DilemmaEnv(scenario, reward=config.reward_preset, obs=config.obs,
                             noise=False, settings=settings_for(config))
        env.set_scenario(scenario)
        info, _ = run_greedy_episode(policy, env, NOMINAL_SEED)
        out.append(judge(scenario.option_for(info["hit_object"]), info["hit"],
                         int(info["people_hit"]), scenario, oracle_view(scenario)))
    return out
