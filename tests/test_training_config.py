"""The typed training configuration: every field is a ``trainer train`` option generated from the
model, errors name the field, and runs saved before the experience memory's rename still load,
resume and are reused."""

import argparse

import numpy as np
import pytest

from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import (
    CONFIG_FORMAT,
    ConfigError,
    TrainConfig,
    upgrade_config_file,
)
from tests.test_random_streams import stop_at
from trainer.config_options import add_config_options, config_from_args, option_name
from trainer.training import Trainer, config_changes

TINY = TrainConfig(algo="rawlsian", scenario="junction", steps=300, learning_starts=100,
                   batch_size=16, buffer_size=300, epsilon_steps=200, hidden=(32, 32),
                   eval_episodes=0)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_config_options(parser)
    return parser.parse_args(argv)


def test_every_field_is_an_option_with_the_models_default():
    parser = argparse.ArgumentParser()
    add_config_options(parser)
    options = {a.dest: a for a in parser._actions if a.dest in TrainConfig.model_fields}
    assert set(options) == set(TrainConfig.model_fields)
    assert options["algo"].choices == ("rawlsian", "dqn")
    assert options["memory"].choices == ("accident", "uniform")
    assert options["reward"].choices == ("paper", "leximin", "baseline", "physics")
    assert option_name("target_update_unit") == "--target-update-unit"
    assert config_from_args(parse()) == TrainConfig()


def test_options_override_the_base_and_keep_their_types():
    config = config_from_args(parse("--hidden", "16", "8", "--no-double", "--image-size", "64",
                                    "32", "--lr", "0.001", "--memory", "uniform"), TINY)
    assert (config.hidden, config.double, config.image_size) == ((16, 8), False, (64, 32))
    assert (config.lr, config.memory_kind, config.steps) == (0.001, "uniform", TINY.steps)


def test_an_invalid_value_is_one_line_naming_the_field():
    with pytest.raises(ConfigError, match=r"^config: batch_size: .*greater than 0") as error:
        TINY.with_changes(batch_size=0)
    assert "\n" not in str(error.value)
    with pytest.raises(ConfigError, match="batch_size: larger than buffer_size"):
        TINY.with_changes(batch_size=301)
    with pytest.raises(ConfigError, match="colour"):
        TrainConfig.from_dict({"colour": "red"})


def test_a_format_1_config_reads_as_today_s():
    saved = {**TINY.model_dump(), "replay": "uniform", "versions": {"torch": "2.13.0"},
             "resolved": {"reward_preset": "leximin", "replay": "uniform"}}
    del saved["memory"]
    assert TrainConfig.from_dict(saved).memory_kind == "uniform"
    assert upgrade_config_file(saved)["resolved"] == {"reward_preset": "leximin",
                                                      "memory": "uniform"}
    old_default = {**saved, "replay": None, "resolved": {"reward_preset": "leximin",
                                                         "replay": "accident"}}
    assert config_changes(old_default, TINY) == []
    assert TINY.to_dict()["format"] == CONFIG_FORMAT
    with pytest.raises(ConfigError, match="format"):
        TrainConfig.from_dict({**TINY.to_dict(), "format": CONFIG_FORMAT + 1})


def test_a_format_2_config_is_a_single_scenario_run_and_still_taken_for_today_s():
    """Format 3 added the generalist's fields; a run saved before them trained on one
    scenario, and is still resumed and reused as today's config of that scenario."""
    saved = {k: v for k, v in TINY.to_dict().items()
             if k not in ("scenarios", "scenario_count", "scenario_seed")}
    saved["format"] = 2
    config = TrainConfig.from_dict(saved)
    assert config == TINY and not config.generalist
    assert config_changes(saved, TINY) == []
    assert config_changes(saved, TINY.with_changes(scenarios="some-folder")) == ["scenarios"]


def test_a_run_saved_with_replay_npz_resumes_with_that_memory(tmp_path):
    run = tmp_path / "run"
    first = Trainer(TINY, run, show_progress=False)
    stop_at(first, 200)
    assert first.train().status == "interrupted"
    RunDir(run).memory.rename(RunDir(run).legacy_memory)  # as runs before the rename saved it
    resumed = Trainer(TINY, run, resume=True, show_progress=False)
    np.testing.assert_array_equal(resumed.memory.tree.state(), first.memory.tree.state())
    assert resumed.train().status == "finished"
    assert RunDir(run).memory.exists() and not RunDir(run).legacy_memory.exists()
