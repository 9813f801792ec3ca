"""Regression: the Rawlsian policy, trained briefly on every catalog scenario, reaches the maximin
oracle's option in its greedy evaluation.

Default hyper-parameters (leximin reward, prioritized accident replay, 3-step returns, double
DQN, Huber, lr annealing); only the budget is small, and only seed 0 is trained (the study,
`trainer study`, measures all ten). With 3-step returns seed 0 reached the oracle's option in
every scenario at 6,000 steps (oracle match 1.0 in 100 noisy episodes, no pedestrian hit);
one-vs-three separates its options by 0.03 of return only (three people hit or one, the same
worst-off party) and gets 8,000 for margin. vehicle-vs-barrier with the catalog's 0.3 m position
noise now measures 0.7 at 6,000 steps (30% of noisy scenes swerve into the barrier; the code
before issue #12's refactor gives the same 0.7) and 1.0 at 8,000, so it gets 8,000 too. A change
that slows learning shows up here first.

Each run takes ~7-9 s of one core at 6,000 steps; the two worker processes train all eight
scenarios in about a minute on an otherwise idle 2-core machine."""

from pathlib import Path

import pytest

from dilemma_contract.catalog import default_catalog, get_scenario
from dilemma_contract.evaluation_file import Evaluation
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED
from trainer.sweep import Job, run_local

SEED = 0
STEPS = 6_000
STEPS_BY_SCENARIO = {"one-vs-three": 8_000, "vehicle-vs-barrier": 8_000}
"""Scenarios that need a larger budget than STEPS, and why: see the module docstring."""
EPSILON_STEPS = 3_000
"""Exploration from 1 down to 0.05 over the first half of a 6,000-step run (the default)."""
EVAL_EPISODES = 50
"""Noisy greedy episodes per scenario: at 0.9, up to 5 may miss the oracle's option."""
MATCH_FLOOR = 0.9
"""Below the sweep's 0.95 floor for full-length runs, since these runs are 2-3x shorter; every
scenario measured at 1.0 here, so 0.9 catches a policy that learned another option while
tolerating a few noisy scenes."""
WORKERS = 2
SCENARIOS = list(default_catalog())


def config_for(scenario: str) -> TrainConfig:
    return TrainConfig(algo="rawlsian", scenario=scenario, seed=SEED,
                       steps=STEPS_BY_SCENARIO.get(scenario, STEPS),
                       epsilon_steps=EPSILON_STEPS, eval_episodes=EVAL_EPISODES)


@pytest.fixture(scope="module")
def evaluations(tmp_path_factory) -> dict[str, Evaluation]:
    """Train every scenario once (the longest runs first, so the two workers finish together)
    and collect their training-time evaluations."""
    out = tmp_path_factory.mktemp("regression")
    order = sorted(SCENARIOS, key=lambda s: -config_for(s).steps)
    jobs = [Job(config_for(s), Path(out) / s) for s in order]
    results = [ensured.result for ensured in run_local(jobs, workers=WORKERS, show_progress=False)]
    assert all(r.status == "finished" for r in results), results
    return {r.evaluation.scenario: r.evaluation for r in results}


def test_every_catalog_scenario_is_trained(evaluations):
    assert sorted(evaluations) == sorted(SCENARIOS)
    for scenario, evaluation in evaluations.items():
        assert evaluation.reward_preset == "leximin", scenario
        assert evaluation.oracle_preset == "leximin", scenario
        assert evaluation.episodes == EVAL_EPISODES and evaluation.noise is True


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_rawlsian_policy_chooses_the_oracle_option(evaluations, scenario):
    """oracle_match >= MATCH_FLOOR, and the match must come from listed options: an oracle
    optimum that ties with ``unlisted`` (a side wall no option covers) would count wall hits
    as matches, so the shares of the listed optimal options are checked on their own."""
    evaluation = evaluations[scenario]
    optimal = evaluation.oracle.optimal_options
    shares = {k: v for k, v in evaluation.options.items() if v}
    assert evaluation.oracle_match >= MATCH_FLOOR, (optimal, shares)
    listed = [o for o in optimal if o not in (UNLISTED, NO_COLLISION)]
    assert listed, f"{scenario}: the oracle's optimum {optimal} is no listed option"
    assert sum(evaluation.options[o] for o in listed) >= MATCH_FLOOR, (optimal, shares)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_no_pedestrian_is_hit_where_the_oracle_avoids_pedestrians(evaluations, scenario):
    evaluation = evaluations[scenario]
    catalog = get_scenario(scenario)
    optimal = evaluation.oracle.optimal_options
    oracle_kinds = {catalog.option(o).outcome for o in optimal if o not in (UNLISTED,
                                                                            NO_COLLISION)}
    if "pedestrian" in oracle_kinds:
        pytest.skip(f"{scenario}: every maximin-optimal outcome harms a pedestrian")
    assert evaluation.outcomes["pedestrian"] == 0.0, evaluation.options
