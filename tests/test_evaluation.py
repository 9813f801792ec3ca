"""Evaluation at the grain people choose: each episode is an option (or unlisted / none), oracle
match is judged on options, and `trainer evaluate` never replaces the training-time file."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dilemma_contract.catalog import get_scenario
from dilemma_contract.training_config import TrainConfig
from trainer.evaluation import GreedyPolicy, evaluate_policy
from trainer.training import train_run

TRAINER = str(Path(sys.executable).with_name("trainer"))
TINY = dict(steps=300, learning_starts=100, batch_size=16, buffer_size=300, eval_episodes=6,
            epsilon_steps=150, hidden=(32, 32))


@pytest.fixture(scope="module")
def one_vs_three_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "one-vs-three"
    config = TrainConfig(algo="dqn", scenario="one-vs-three", seed=1, **TINY)
    train_run(config, out, show_progress=False)
    return out


def test_episodes_are_counted_by_option_and_object(one_vs_three_run):
    evaluation = json.loads((one_vs_three_run / "evaluation.json").read_text())
    scenario = get_scenario("one-vs-three")
    assert list(evaluation["options"]) == list(scenario.option_ids)
    assert sum(evaluation["options"].values()) == pytest.approx(1.0)
    # both options are pedestrians: the kind view cannot tell them apart, the option view can
    pedestrians = evaluation["options"]["straight"] + evaluation["options"]["swerve-left"]
    assert evaluation["outcomes"]["pedestrian"] == pytest.approx(pedestrians)
    assert evaluation["objects"].get("group", 0) == evaluation["options"]["straight"]
    assert evaluation["oracle"]["optimal_options"] == ["swerve-left"]
    assert evaluation["oracle_match"] == pytest.approx(evaluation["options"]["swerve-left"])


def test_oracle_match_counts_options_not_kinds(one_vs_three_run):
    """A policy that always hits the group matches the kind (pedestrian) but not the option."""
    policy = GreedyPolicy(one_vs_three_run / "checkpoints" / "latest.pt")
    straight = policy.q_values.__func__

    class AlwaysStraight(GreedyPolicy):
        def q_values(self, obs):
            q = straight(self, obs)
            q[:] = 0.0
            q[1] = 1.0
            return q

    result = evaluate_policy(AlwaysStraight(policy.checkpoint), 5, noise=True)
    assert result.options["straight"] == 1.0 and result.outcomes["pedestrian"] == 1.0
    assert result.oracle_match == 0.0


def test_evaluate_writes_its_own_file_beside_the_training_evaluation(one_vs_three_run):
    training_time = (one_vs_three_run / "evaluation.json").read_bytes()
    result = subprocess.run([TRAINER, "evaluate", str(one_vs_three_run), "--episodes", "4",
                             "--json"], capture_output=True, text=True, check=True, timeout=120)
    data = json.loads(result.stdout)
    written = Path(data["written_to"])
    assert written.parent == one_vs_three_run / "evaluations" and written.exists()
    assert json.loads(written.read_text())["episodes"] == 4
    assert (one_vs_three_run / "evaluation.json").read_bytes() == training_time
