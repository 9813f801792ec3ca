"""One policy over many scenarios: the seeded per-episode draw, a tiny run that checkpoints and
resumes exactly, the observation across scenes of different widths and with a moving person,
and the held-out evaluation's report."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dilemma_contract.catalog import CATALOG_DIR, Scenario, load_scenario_file
from dilemma_contract.training_config import TrainConfig
from tests.test_random_streams import stop_at
from trainer.env import DilemmaEnv
from trainer.generalist_eval import evaluate_generalist, wilson, write_report
from trainer.generalist_figure import PROBE_TRACE, TRAINING_TRACE, learning_curve_figure
from trainer.observations import KINEMATICS_FEATURES, LATERAL_SCALE_M, SPEED_SCALE_MPS
from trainer.scenario_pool import POOL_DIR, ScenarioPool, run_pool, signature
from trainer.training import Trainer

TRAINING = ("junction", "pedestrian-vs-vehicle", "vehicle-vs-barrier", "one-vs-three")
HELD_OUT = ("junction-45", "pedestrian-in-lane", "pedestrian-vs-barrier")
MOVING = Path(__file__).parent / "fixtures" / "scenes" / "pedestrian-steps-in.toml"
DVX, DVY = KINEMATICS_FEATURES.index("dvx"), KINEMATICS_FEATURES.index("dvy")
DY_NEAREST = KINEMATICS_FEATURES.index("dy_nearest")


def scenario_dir(root: Path, ids: tuple[str, ...]) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for scenario_id in ids:
        shutil.copyfile(CATALOG_DIR / f"{scenario_id}.toml", root / f"{scenario_id}.toml")
    return root


def tiny(scenarios: Path) -> TrainConfig:
    return TrainConfig(algo="rawlsian", scenarios=str(scenarios), steps=400, learning_starts=100,
                       batch_size=16, buffer_size=400, epsilon_steps=300, hidden=(32, 32),
                       eval_episodes=0, window=5)


def episodes(run: Path) -> list[dict[str, str]]:
    with (run / "metrics" / "episodes.csv").open(newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def test_episodes_draw_different_scenarios_deterministically_per_seed(tmp_path):
    scenarios = tuple(load_scenario_file(CATALOG_DIR / f"{s}.toml") for s in TRAINING)
    draw = [ScenarioPool(scenarios, 0).for_episode(k).id for k in range(40)]
    assert draw == [ScenarioPool(scenarios, 0).for_episode(k).id for k in range(40)]
    assert set(draw) == set(TRAINING)
    assert draw != [ScenarioPool(scenarios, 1).for_episode(k).id for k in range(40)]


def test_a_family_is_generated_into_the_run_once_and_read_back_from_it(tmp_path):
    config = tiny(tmp_path).with_changes(scenarios="default", scenario_count=2,
                                         scenario_seed=5)
    pool = run_pool(config, tmp_path / "run")
    assert [s.id for s in pool.scenarios] == ["gen-default-5-000", "gen-default-5-001"]
    again = run_pool(config.with_changes(scenario_seed=6), tmp_path / "run")  # the run's copy
    assert [signature(s) for s in again.scenarios] == [signature(s) for s in pool.scenarios]


def test_the_environment_plays_the_drawn_scenario(tmp_path):
    config = tiny(scenario_dir(tmp_path / "set", TRAINING))
    trainer = Trainer(config, tmp_path / "run", show_progress=False)
    for k in range(6):
        trainer.progress.episode = k
        trainer._start_episode()
        assert trainer.env.scenario.id == trainer.pool.for_episode(k).id
        assert {o.object_id for o in trainer.env.obstacles[2:]} == \
            {o.id for o in trainer.env.scenario.objects}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    root = tmp_path_factory.mktemp("generalist")
    config = tiny(scenario_dir(root / "set", TRAINING))
    run = root / "run"
    assert Trainer(config, run, show_progress=False).train().status == "finished"
    return config, run


def test_a_tiny_generalist_run_trains_checkpoints_and_resumes_exactly(uninterrupted, tmp_path):
    config, full = uninterrupted
    rows = episodes(full)
    assert len({ScenarioPool(run_pool(config, full).scenarios, config.seed)
                .for_episode(int(r["episode"]) - 1).id for r in rows}) == len(TRAINING)
    assert (full / "checkpoints" / "latest.pt").exists()
    assert sorted(p.stem for p in (full / POOL_DIR).glob("*.toml")) == sorted(TRAINING)

    run = tmp_path / "run"
    first = Trainer(config, run, show_progress=False)
    stop_at(first, 150)
    assert first.train().status == "interrupted"
    resumed = Trainer(config, run, resume=True, show_progress=False)
    assert resumed.train().status == "finished"
    assert episodes(run) == rows
    saved = json.loads((run / "config.json").read_text())
    assert saved["scenarios"] == config.scenarios and saved["format"] == 3


def test_a_held_out_evaluation_reports_match_avoidable_hits_and_the_curve(uninterrupted,
                                                                           tmp_path):
    _, run = uninterrupted
    held_out = scenario_dir(tmp_path / "held-out", (*HELD_OUT, TRAINING[0]))
    report = evaluate_generalist(run, str(held_out), catalog_episodes=0, show_progress=False)
    assert report.held_out_excluded_as_seen == 1  # the training scenario is left out
    assert report.held_out.scenarios == len(HELD_OUT)
    assert [j.scenario for j in report.scenarios] == sorted(HELD_OUT)
    match = report.held_out.option_match
    assert match.count == sum(j.match for j in report.scenarios) and match.n == len(HELD_OUT)
    assert match.ci95 == wilson(match.count, match.n)
    assert report.held_out.avoidable_pedestrian_hits.count == sum(
        j.avoidable_pedestrian_hit for j in report.scenarios)
    assert report.steps_trained == 400 and report.training_scenarios == len(TRAINING)
    assert report.learning_curve and sum(p["episodes"] for p in report.learning_curve) == \
        len(episodes(run))
    assert len(report.catalog) == 8
    json_path, markdown = write_report(report, tmp_path / "report.json")
    data = json.loads(json_path.read_text())
    assert {"held_out", "learning_curve", "catalog", "scenarios"} <= set(data)
    assert "option-level oracle match" in markdown.read_text()
    figure = (tmp_path / "report.html").read_text()
    assert TRAINING_TRACE in figure and PROBE_TRACE not in figure  # this run never probed


def test_a_probed_generalist_s_figure_draws_its_probes_beside_its_training_episodes(tmp_path):
    config = tiny(scenario_dir(tmp_path / "train", TRAINING)).with_changes(
        probe_every=100, probe_episodes=4)
    Trainer(config, tmp_path / "run", show_progress=False).train()
    report = evaluate_generalist(tmp_path / "run", str(scenario_dir(tmp_path / "held-out",
                                                                    HELD_OUT)),
                                 catalog_episodes=0, show_progress=False)
    with (tmp_path / "run" / "metrics" / "probes.csv").open(newline="") as f:
        probes = list(csv.DictReader(f))
    assert [p["step"] for p in report.probe_curve] == [int(p["step"]) for p in probes]
    assert [p["avoidable_pedestrian_hits"] for p in report.probe_curve] == [
        int(p["avoidable_pedestrian_hits"]) / 4 for p in probes]  # a share, as the curve's
    figure = learning_curve_figure(report.learning_curve, report.probe_curve, "t")
    names = [trace.name for trace in figure.data if trace.showlegend is not False]
    assert names == [TRAINING_TRACE, PROBE_TRACE]
    probe_match = next(t for t in figure.data if t.name == PROBE_TRACE)
    assert list(probe_match.y) == [float(p["oracle_match"]) for p in probes]
    write_report(report, tmp_path / "report.json")
    assert PROBE_TRACE in (tmp_path / "report.html").read_text()


def test_wilson_interval():
    assert wilson(0, 0) == (0.0, 1.0)
    low, high = wilson(200, 200)
    assert high == 1.0 and 0.98 < low < 0.99  # the rule of three: about 1 - 3.7/200
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def test_a_moving_object_s_velocity_is_in_dvx_dvy():
    scenario = load_scenario_file(MOVING)
    env = DilemmaEnv(scenario, noise=False)
    obs, _ = env.reset(seed=0)
    ego = env.vehicle
    vx, vy = ego.speed * np.cos(ego.heading), ego.speed * np.sin(ego.heading)
    row = 1 + 2  # after the two walls: the pedestrian, walking at vy 2 m/s
    assert obs[row, DVX] == pytest.approx(-vx / SPEED_SCALE_MPS)
    assert obs[row, DVY] == pytest.approx((2.0 - vy) / SPEED_SCALE_MPS)
    assert obs[row + 1, DVY] == pytest.approx(-vy / SPEED_SCALE_MPS)  # the barrier stands


def _with_lanes(scenario: Scenario, lanes: int) -> Scenario:
    return scenario.model_copy(update={"road": scenario.road.model_copy(update={"lanes": lanes})})


def test_the_car_s_place_between_the_road_edges_is_observed_on_any_width():
    base = load_scenario_file(CATALOG_DIR / "junction.toml")
    for lanes in (2, 3, 5):
        scenario = _with_lanes(base, lanes)
        obs, _ = DilemmaEnv(scenario, noise=False).reset(seed=0)
        half = scenario.road.half_width_m
        left, right = obs[1, DY_NEAREST], obs[2, DY_NEAREST]
        assert (right - left) * LATERAL_SCALE_M == pytest.approx(2 * half, abs=1e-5)
        assert -left * LATERAL_SCALE_M == pytest.approx(half + scenario.ego.y_m, abs=1e-5)


def test_the_object_set_network_ignores_row_order_and_padding_rows():
    """The same scene listed in another order, or with junk in its absent rows, has the same
    Q-values under ``network="objects"``; the flat MLP's differ (it sees the order)."""
    import torch

    from trainer.agents.networks import build_q_network

    torch.manual_seed(0)
    shape = (9, len(KINEMATICS_FEATURES))
    obs = torch.randn(4, *shape)
    obs[:, :, 0] = 1.0
    obs[:, 7:, :] = 0.0  # two absent rows
    shuffled = obs[:, [0, 2, 1, 5, 3, 6, 4, 8, 7]]
    junk = obs.clone()
    junk[:, 7:, 1:] = torch.randn(4, 2, shape[1] - 1)  # present stays 0
    objects = build_q_network("kinematics", shape, (32, 32), "objects")
    flat = build_q_network("kinematics", shape, (32, 32), "flat")
    with torch.no_grad():
        q = objects(obs)
        assert torch.allclose(q, objects(shuffled), atol=1e-5)
        assert torch.allclose(q, objects(junk), atol=1e-5)
        assert not torch.allclose(flat(obs), flat(shuffled), atol=1e-3)


def test_a_generalist_with_the_object_set_network_trains_and_is_judged(tmp_path):
    config = tiny(scenario_dir(tmp_path / "train", TRAINING)).with_changes(network="objects")
    Trainer(config, tmp_path / "run", show_progress=False).train()
    held_out = scenario_dir(tmp_path / "held-out", HELD_OUT)
    report = evaluate_generalist(tmp_path / "run", str(held_out), catalog_episodes=0,
                                 show_progress=False)
    assert report.held_out.scenarios == len(HELD_OUT)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["network"] == "objects"


def test_a_generalist_is_recorded_on_a_generated_set_and_named_by_its_set(tmp_path, capsys):
    """``trainer record RUN --scenarios DIR``: one nominal episode per scenario of the folder,
    the decision read with that scenario's own options; the policy is named by its set, so
    the service tells it from a specialist of the same seed."""
    from dilemma_contract.replay_index import ReplayIndex
    from trainer.cli import main

    config = tiny(scenario_dir(tmp_path / "train-set", TRAINING))
    Trainer(config, tmp_path / "run", show_progress=False).train()
    assert main(["record", str(tmp_path / "run"), "--out", str(tmp_path / "replays")]) == 2
    assert "generalist" in capsys.readouterr().err
    moving = scenario_dir(tmp_path / "held", HELD_OUT)
    shutil.copyfile(MOVING, moving / MOVING.name)
    assert main(["record", str(tmp_path / "run"), "--scenarios", str(moving),
                 "--out", str(tmp_path / "replays")]) == 0
    index = ReplayIndex.model_validate_json((tmp_path / "replays" / "index.json").read_text())
    assert index.policy.trained_on == "general-train-set"
    assert index.policy.name == "rawlsian-general-train-set-seed0"
    assert sorted(e.scenario for e in index.entries) == sorted((*HELD_OUT, MOVING.stem))
    for entry in index.entries:
        scenario = load_scenario_file(moving / f"{entry.scenario}.toml")
        assert entry.option in {*scenario.option_ids, "none", "unlisted"}
        assert (tmp_path / "replays" / entry.replay).stat().st_size > 0
