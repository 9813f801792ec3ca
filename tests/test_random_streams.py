"""Every random stream of a run comes from its seed (trainer/seeding.py): seeds and purposes are
independent, the same seed repeats a run exactly, and a resumed run matches an uninterrupted one."""

import csv

import numpy as np
import pytest

from dilemma_contract.training_config import TrainConfig
from trainer.checkpoints import load_checkpoint
from trainer.seeding import Stream, episode_seed, generator, sequence
from trainer.training import Trainer

DRAWS = 1000
TINY = TrainConfig(algo="rawlsian", scenario="junction", steps=600, learning_starts=100,
                   batch_size=16, buffer_size=400, epsilon_steps=300, hidden=(32, 32),
                   eval_episodes=0, window=5)


def draws(seed: int) -> dict[str, set[int]]:
    """The first DRAWS outputs of every stream of ``seed``, as it is used."""
    out = {s.name: set(generator(seed, s).integers(0, 2**63, DRAWS).tolist())
           for s in (Stream.EXPLORATION, Stream.MEMORY)}
    out |= {s.name: {episode_seed(seed, s, i) for i in range(DRAWS)}
            for s in (Stream.SCENE, Stream.EVALUATION)}
    out |= {s.name: set((sequence(seed, s).generate_state(DRAWS, np.uint64) >> 1).tolist())
            for s in (Stream.NETWORK, Stream.LIBRARIES)}
    return out


@pytest.mark.parametrize("seed", [0, 1, 41])
def test_no_stream_of_a_seed_overlaps_any_stream_of_it_or_the_next_seed(seed):
    mine, next_seed = draws(seed), draws(seed + 1)
    for name, values in mine.items():
        assert len(values) == DRAWS, f"{name} repeats itself"
        for other_name, other in mine.items():
            if other_name != name:
                assert not values & other, f"seed {seed}: {name} overlaps {other_name}"
        for other_name, other in next_seed.items():
            assert not values & other, f"seed {seed} {name} overlaps seed {seed + 1} {other_name}"


def test_memory_stream_is_not_the_next_seeds_default_stream():
    """What the experience memory used before: default_rng(seed + 1), seed + 1's own stream."""
    for seed in range(5):
        memory = generator(seed, Stream.MEMORY).integers(0, 2**63, DRAWS)
        for old in (np.random.default_rng(seed), np.random.default_rng(seed + 1)):
            assert not set(memory.tolist()) & set(old.integers(0, 2**63, DRAWS).tolist())


def test_streams_are_spawned_children_of_the_seed():
    children = np.random.SeedSequence(7).spawn(len(Stream) + 1)
    for stream in Stream:
        assert (sequence(7, stream).generate_state(4) == children[stream].generate_state(4)).all()


def rows(path):
    with open(path, newline="") as handle:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(handle)]


def metrics(run):
    return rows(run / "metrics" / "episodes.csv"), rows(run / "metrics" / "windows.csv")


def weights(run):
    return load_checkpoint(run / "checkpoints" / "latest.pt")["agent"]["online"]


def same_weights(a, b):
    return a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)


def stop_at(trainer: Trainer, step: int, crash: bool = False) -> None:
    """Ask ``trainer`` to stop (or make it fail) once it reaches ``step``."""
    choose = trainer.explorer.choose

    def choosing(greedy, obs, epsilon, rng):
        if trainer.progress.step >= step:
            if crash:
                raise RuntimeError("simulated crash")
            trainer.request_stop()
        return choose(greedy, obs, epsilon, rng)

    trainer.explorer.choose = choosing


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    run = tmp_path_factory.mktemp("streams") / "whole"
    assert Trainer(TINY, run, show_progress=False).train().status == "finished"
    return run


def test_same_seed_twice_gives_identical_runs_and_another_seed_does_not(uninterrupted, tmp_path):
    Trainer(TINY, tmp_path / "again", show_progress=False).train()
    assert metrics(tmp_path / "again") == metrics(uninterrupted)
    assert same_weights(weights(tmp_path / "again"), weights(uninterrupted))
    other = TINY.with_changes(seed=1)
    Trainer(other, tmp_path / "seed1", show_progress=False).train()
    assert metrics(tmp_path / "seed1")[0] != metrics(uninterrupted)[0]


def test_resume_after_a_stop_mid_window_matches_an_uninterrupted_run(uninterrupted, tmp_path):
    run = tmp_path / "stopped"
    first = Trainer(TINY, run, show_progress=False)
    stop_at(first, 250)
    assert first.train().status == "interrupted"
    saved = load_checkpoint(run / "checkpoints" / "latest.pt")["progress"]
    assert 250 <= saved["step"] < TINY.steps and saved["window_returns"], "stopped mid-window"
    assert Trainer(TINY, run, resume=True, show_progress=False).train().status == "finished"
    assert metrics(run) == metrics(uninterrupted)
    assert same_weights(weights(run), weights(uninterrupted))


def test_resume_after_a_crash_drops_the_rows_after_the_checkpoint_and_matches(tmp_path):
    config = TINY.with_changes(window=1)  # latest.pt every 10 ep.
    whole = tmp_path / "whole"
    Trainer(config, whole, show_progress=False).train()
    run = tmp_path / "crashed"
    first = Trainer(config, run, show_progress=False)
    stop_at(first, 400, crash=True)
    with pytest.raises(RuntimeError, match="simulated crash"):
        first.train()
    saved = load_checkpoint(run / "checkpoints" / "latest.pt")["progress"]["episode"]
    assert len(rows(run / "metrics" / "episodes.csv")) > saved, "rows beyond the checkpoint"
    Trainer(config, run, resume=True, show_progress=False).train()
    assert metrics(run) == metrics(whole)
