"""The weight average a run reports: an exponential average of the online weights, which never
changes how the run trains, and which checkpoints, resumes and evaluations carry."""

import numpy as np
import pytest
import torch

from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import TrainConfig
from tests.test_ablation import SMALL, interrupt_at, resume, rows
from trainer.agents.flat_adam import flatten_parameters
from trainer.agents.networks import MLPQNetwork, q_values_of_one
from trainer.agents.weight_average import WARMUP, WeightAverage
from trainer.checkpoints import load_checkpoint
from trainer.env import DilemmaEnv
from trainer.evaluation import GreedyPolicy
from trainer.probes import GreedyProbe
from trainer.training import Trainer


def test_the_average_is_the_exponential_average_of_the_online_weights():
    online, copy = MLPQNetwork((3, 4), (8,)), MLPQNetwork((3, 4), (8,))
    flat, _ = flatten_parameters(online)
    average = WeightAverage(copy, online, decay=0.95)
    expected = flat.clone()
    generator = torch.Generator().manual_seed(0)
    for n in range(1, 40):
        with torch.no_grad():
            flat.copy_(torch.randn(flat.shape, generator=generator))
        average.update(flat)
        decay = min(0.95, (1 + n) / (WARMUP + n))
        expected = decay * expected + (1 - decay) * flat
    averaged = torch.cat([p.detach().reshape(-1) for p in copy.parameters()])
    assert torch.allclose(averaged, expected, atol=1e-6)
    assert not torch.allclose(averaged, flat)
    assert all(p.grad is None for p in copy.parameters())  # never trained: no gradients
    obs = np.ones((3, 4), dtype=np.float32)
    assert np.allclose(average.q_values(obs), q_values_of_one(copy, obs))


def test_a_decay_outside_zero_to_one_is_refused():
    with pytest.raises(ValueError, match="not in"):
        WeightAverage(MLPQNetwork((3, 4), (8,)), MLPQNetwork((3, 4), (8,)), decay=1.0)
    with pytest.raises(ValueError, match="weight_average"):
        TrainConfig(weight_average=1.0)


def test_an_averaging_run_trains_as_without_and_reports_and_resumes_its_average(tmp_path):
    averaged = TrainConfig(weight_average=0.99, probe_every=150, probe_episodes=4, **SMALL)
    plain_run, whole_run, resumed_run = tmp_path / "plain", tmp_path / "whole", tmp_path / "resumed"
    Trainer(TrainConfig(**SMALL), plain_run, show_progress=False).train()
    trainer = Trainer(averaged, whole_run, show_progress=False)
    assert trainer.probe is not None
    judged = []
    measure = trainer.probe.measure
    trainer.probe.measure = lambda policy: judged.append(policy) or measure(policy)
    trainer.train()
    assert judged and all(p is trainer.agent.average for p in judged)  # probes judge the average
    # the average never acts while training: every episode is the plain run's
    assert rows(RunDir(whole_run).episodes_csv) == rows(RunDir(plain_run).episodes_csv)

    interrupt_at(averaged, resumed_run, 450)
    resume(averaged, resumed_run)
    whole = load_checkpoint(RunDir(whole_run).latest)["agent"]
    again = load_checkpoint(RunDir(resumed_run).latest)["agent"]
    assert whole["average_updates"] == again["average_updates"] > 0
    for name, tensor in whole["averaged"].items():
        assert torch.equal(tensor, again["averaged"][name]), name  # resumed exactly
        assert not torch.equal(tensor, whole["online"][name]), name

    env = DilemmaEnv("junction")
    obs, _ = env.reset(seed=0)
    policy = GreedyPolicy(RunDir(whole_run).latest)
    network = MLPQNetwork(obs.shape, averaged.hidden)
    network.load_state_dict(whole["averaged"])
    assert np.array_equal(policy.q_values(obs), q_values_of_one(network, obs))
    online = GreedyPolicy(RunDir(whole_run).latest, weights="online")
    network.load_state_dict(whole["online"])
    assert (policy.weights, online.weights) == ("average", "online")
    assert np.array_equal(online.q_values(obs), q_values_of_one(network, obs))
    assert not np.allclose(policy.q_values(obs), online.q_values(obs))
    assert GreedyPolicy(RunDir(plain_run).latest).weights == "online"  # it keeps no average

    # the probes judged the average: its best checkpoint replays the verdict it was kept for
    best = max(rows(RunDir(whole_run).probes_csv, drop=()),
               key=lambda r: (float(r["oracle_match"]), -int(r["avoidable_pedestrian_hits"]),
                              int(r["step"])))
    replayed = GreedyProbe(averaged, None).measure(GreedyPolicy(RunDir(whole_run).best_probe))
    assert replayed.oracle_match == pytest.approx(float(best["oracle_match"]))
