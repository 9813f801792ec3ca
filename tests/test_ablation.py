"""The accident-replay ablation: probes that follow the greedy decision without changing
training, the steps-to-level and relapse reading of a probe curve, the paired comparison, and a
tiny end-to-end ablation whose report agrees with its runs."""

import csv
import json

import pytest

from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import TrainConfig
from tests.test_random_streams import stop_at
from trainer.ablation import (
    ARMS,
    AblationPlan,
    ProbePoint,
    plan_tasks,
    relapses,
    run_ablation,
    steps_to_level,
)
from trainer.ablation_report import build_report, censored_steps, write_report
from trainer.checkpoints import load_checkpoint
from trainer.evaluation import GreedyPolicy
from trainer.probes import GreedyProbe
from trainer.training import Trainer

SMALL = dict(scenario="junction", steps=900, learning_starts=200, batch_size=16,
             buffer_size=900, epsilon_steps=500, hidden=(32, 32), eval_episodes=0, window=5)


def rows(path, drop=("wall_s",)):
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def curve(*matches, every=100):
    return [ProbePoint(step=(i + 1) * every, oracle_match=m) for i, m in enumerate(matches)]


def test_probing_leaves_training_exactly_as_it_was(tmp_path):
    probed, plain = tmp_path / "probed", tmp_path / "plain"
    Trainer(TrainConfig(probe_every=300, probe_episodes=4, **SMALL), probed,
            show_progress=False).train()
    Trainer(TrainConfig(**SMALL), plain, show_progress=False).train()
    assert rows(RunDir(probed).episodes_csv) == rows(RunDir(plain).episodes_csv)
    assert not RunDir(plain).probes_csv.exists()
    probes = rows(RunDir(probed).probes_csv, drop=())
    steps = [int(r["step"]) for r in probes]
    assert len(steps) == 3 and steps == sorted(steps) and steps[-1] == 900  # ~300, ~600, end
    assert all(r["episodes"] == "4" and 0.0 <= float(r["oracle_match"]) <= 1.0 for r in probes)


def interrupt_at(config, run, step):
    """Train ``run`` until it is stopped at ``step``, as Ctrl-C would."""
    first = Trainer(config, run, show_progress=False)
    stop_at(first, step)
    assert first.train().status == "interrupted"


def resume(config, run):
    assert Trainer(config, run, resume=True, show_progress=False).train().status == "finished"


def test_a_resumed_run_drops_probes_logged_after_its_checkpoint(tmp_path):
    run = tmp_path / "run"
    config = TrainConfig(probe_every=200, probe_episodes=2, **SMALL)
    interrupt_at(config, run, 500)
    saved = rows(RunDir(run).probes_csv, drop=())
    with RunDir(run).probes_csv.open("a", newline="") as f:  # as if logged, then a crash
        f.write("700,99,2,1.0,0\n")
    resume(config, run)
    steps = [int(r["step"]) for r in rows(RunDir(run).probes_csv, drop=())]
    assert steps[:len(saved)] == [int(r["step"]) for r in saved]
    assert steps == sorted(set(steps)) and 700 not in steps and steps[-1] == 900


def best_probe(probes):
    """The probe a run should keep: best match, then fewest avoidable hits, then the latest."""
    return max(probes, key=lambda r: (float(r["oracle_match"]),
                                      -int(r["avoidable_pedestrian_hits"]), int(r["step"])))


def test_the_best_probe_is_kept_and_scores_again_what_it_scored(tmp_path):
    """best-probe.pt survives an interruption, and its policy replays its probe's verdict."""
    run = tmp_path / "run"
    config = TrainConfig(probe_every=150, probe_episodes=6, **SMALL)
    interrupt_at(config, run, 450)
    before = best_probe(rows(RunDir(run).probes_csv, drop=()))
    assert load_checkpoint(RunDir(run).best_probe)["progress"]["step"] == int(before["step"])
    resume(config, run)
    probes = rows(RunDir(run).probes_csv, drop=())
    best = best_probe(probes)
    assert len(probes) >= 5 and int(best["step"]) >= int(before["step"])
    payload = load_checkpoint(RunDir(run).best_probe)
    assert payload["progress"]["step"] == int(best["step"])
    assert payload["progress"]["best_probe"] == [float(best["oracle_match"]),
                                                 -int(best["avoidable_pedestrian_hits"])]
    replayed = GreedyProbe(config, None).measure(GreedyPolicy(RunDir(run).best_probe))
    assert replayed.oracle_match == pytest.approx(float(best["oracle_match"]))
    assert replayed.avoidable_pedestrian_hits == int(best["avoidable_pedestrian_hits"])


@pytest.mark.parametrize("matches, level, expected_steps, expected_relapses", [
    ((0.0, 0.5, 1.0, 1.0, 1.0), 0.9, 300, 0),
    ((0.0, 1.0, 0.2, 1.0, 0.9), 0.9, 400, 1),   # held from 400 on, after one relapse
    ((1.0, 0.0, 1.0, 0.0, 1.0), 0.9, 500, 2),
    ((1.0, 1.0, 1.0, 1.0, 0.8), 0.9, None, 1),  # lost at the end: not reached
    ((0.0, 0.1), 0.9, None, 0),
])
def test_steps_to_level_is_where_the_curve_stays_up_to_the_end(matches, level, expected_steps,
                                                               expected_relapses):
    assert steps_to_level(curve(*matches), level) == expected_steps
    assert relapses(curve(*matches), level) == expected_relapses


@pytest.fixture(scope="module")
def tiny_ablation(tmp_path_factory):
    out = tmp_path_factory.mktemp("ablation")
    plan = AblationPlan(groups=("scenes", "general"), seeds=2, scenes=("junction",),
                        scene_steps=700, general_train=3, general_held_out=3, general_steps=700,
                        general_buffer=700, probe_every=350, probe_episodes=3,
                        final_episodes=4)
    outcomes = run_ablation(plan, out, workers=2, show_progress=False)
    return plan, out, outcomes


def test_a_tiny_ablation_trains_every_arm_and_its_report_agrees_with_the_runs(tiny_ablation):
    plan, out, outcomes = tiny_ablation
    assert {(o.task, o.arm, o.seed) for o in outcomes} == {
        (t, a.name, s) for t in ("junction", "general") for a in ARMS for s in range(2)}
    general = plan_tasks(plan, out)[-1]
    for o in outcomes:
        config = json.loads((out / "runs" / o.task / o.arm / f"seed{o.seed}" / "config.json")
                            .read_text())
        assert f"{config['reward']}-{config['memory']}" == o.arm
        assert config["probe_every"] == 350 and len(o.probes) >= 2
        expected = plan.final_episodes if o.task == "junction" else len(general.judged_on)
        assert o.final.episodes == expected
    report = build_report(outcomes, plan)
    assert len(report.comparisons) == 2 * 3 and all(c.pairs == 2 for c in report.comparisons)
    scenes_paper = next(c for c in report.comparisons
                        if c.group == "scenes" and c.reward == "paper")
    accident = [o for o in outcomes if o.task == "junction" and o.arm == "paper-accident"]
    assert scenes_paper.final_mean_accident == pytest.approx(
        sum(o.final.matches / o.final.episodes for o in accident) / 2, abs=1e-4)
    assert scenes_paper.steps_median_accident == pytest.approx(
        sum(censored_steps(o, plan) for o in accident) / 2)
    uniform = [o for o in outcomes if o.task == "junction" and o.arm == "paper-uniform"]
    assert (scenes_paper.relapses_accident, scenes_paper.relapses_uniform) == (
        sum(o.relapses for o in accident), sum(o.relapses for o in uniform))
    assert "relapses" in scenes_paper.verdict
    written = write_report(outcomes, plan, out, "trainer ablation (test)", out / "copy.md")
    text = (out / "ablation.md").read_text()
    assert text == (out / "copy.md").read_text() and "## Conclusion" in text
    assert all(line in text for line in written.conclusion)
    assert (out / "ablation-curves.html").stat().st_size > 100_000  # plotly inlined: offline


def test_a_second_ablation_reuses_every_finished_run_and_judgement(tiny_ablation):
    plan, out, outcomes = tiny_ablation
    checkpoint = out / "runs" / "junction" / "paper-accident" / "seed0" / "checkpoints" / \
        "latest.pt"
    before = checkpoint.stat().st_mtime_ns
    again = run_ablation(plan, out, workers=1, show_progress=False)
    assert checkpoint.stat().st_mtime_ns == before
    assert [o.model_dump() for o in again] == [o.model_dump() for o in outcomes]
