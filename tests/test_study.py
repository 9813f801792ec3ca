"""``trainer study`` at a tiny budget: 2 scenarios x 2 algorithms x 2 seeds, the report read back
against the run directories, and a second call that reuses every finished run."""

import argparse
import csv
import json
import re
import time

import numpy as np
import pytest

from dilemma_contract.catalog import get_scenario
from dilemma_contract.evaluation_file import read_evaluation
from dilemma_contract.metrics import minimum_reward
from trainer.cli_study import register
from trainer.study import StudyError, evaluation_is_current

SCENARIOS = ("vehicle-vs-barrier", "one-vs-three")
"""One where the oracle avoids pedestrians, one where it cannot."""
ALGOS = ("rawlsian", "dqn")
SEEDS = 2
TINY_CONFIG = {"learning_starts": 100, "batch_size": 16, "buffer_size": 400,
               "epsilon_steps": 200, "hidden": [32, 32]}


def study(*args: str) -> int:
    parser = argparse.ArgumentParser(prog="trainer")
    register(parser.add_subparsers(dest="command", required=True))
    parsed = parser.parse_args(["study", *args])
    return parsed.func(parsed)


def study_args(tmp, steps=300):
    return ["--scenarios", ",".join(SCENARIOS), "--algos", ",".join(ALGOS),
            "--seeds", str(SEEDS), "--steps", str(steps), "--eval-episodes", "5",
            "--workers", "2", "--out", str(tmp / "study"), "--results",
            str(tmp / "docs" / "results.md"), "--config-file", str(tmp / "tiny.json")]


def run_dirs(out):
    return [out / s / f"{a}-seed{seed}" for s in SCENARIOS for a in ALGOS for seed in range(SEEDS)]


def checkpoint_mtimes(out):
    return {run: (run / "checkpoints" / "latest.pt").stat().st_mtime_ns for run in run_dirs(out)}


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    (tmp / "tiny.json").write_text(json.dumps(TINY_CONFIG))
    assert study(*study_args(tmp)) == 0
    out = tmp / "study"
    return tmp, out, json.loads((out / "summary.json").read_text()), checkpoint_mtimes(out)


def recompute(run):
    """What a run directory says, computed here without the study's code."""
    evaluation = json.loads((run / "evaluation.json").read_text())
    with open(run / "metrics" / "windows.csv", newline="") as handle:
        window_minimums = [float(row["min"]) for row in csv.DictReader(handle)]
    return evaluation, minimum_reward(window_minimums)


def scenario(summary, scenario_id):
    return next(s for s in summary["scenarios"] if s["scenario"] == scenario_id)


def test_summary_equals_a_recomputation_from_the_run_directories(first):
    _, out, summary, _ = first
    assert summary["record"]["runs"] == len(SCENARIOS) * len(ALGOS) * SEEDS
    assert [s["scenario"] for s in summary["scenarios"]] == list(SCENARIOS)
    for scenario_id in SCENARIOS:
        result = scenario(summary, scenario_id)
        oracle = json.loads((out / scenario_id / "rawlsian-seed0" / "evaluation.json")
                            .read_text())["oracle"]
        assert result["oracle"]["optimal_options"] == oracle["optimal_options"]
        for algo in result["algorithms"]:
            runs = [out / scenario_id / f"{algo['algo']}-seed{s}" for s in range(SEEDS)]
            evaluations, minimums = zip(*(recompute(r) for r in runs), strict=True)
            matches = [e["oracle_match"] for e in evaluations]
            for option, share in algo["option_shares"].items():
                assert share == pytest.approx(np.mean([e["options"][option] for e in evaluations]))
            assert algo["oracle_match_mean"] == pytest.approx(np.mean(matches))
            assert algo["oracle_match_std"] == pytest.approx(np.std(matches))
            assert algo["seeds_matching_oracle"] == sum(m >= 0.95 for m in matches)
            assert algo["seeds_with_pedestrian_hit"] == sum(
                e["outcomes"]["pedestrian"] > 0 for e in evaluations)
            assert algo["minimum_reward_mean"] == pytest.approx(np.mean(minimums))
            assert algo["minimum_reward_std"] == pytest.approx(np.std(minimums))
    assert scenario(summary, "vehicle-vs-barrier")["oracle"]["avoids_pedestrians"] is True
    assert scenario(summary, "one-vs-three")["oracle"]["avoids_pedestrians"] is False


def section(markdown, scenario_id):
    return markdown.split(f"### {scenario_id} ")[1].split("\n### ")[0]


def test_results_page_has_a_row_per_scenario_and_algorithm_with_those_numbers(first):
    tmp, out, summary, _ = first
    markdown = (out / "results.md").read_text()
    assert (tmp / "docs" / "results.md").read_text() == markdown
    assert summary["record"]["command"] in markdown
    for scenario_id in SCENARIOS:
        result = scenario(summary, scenario_id)
        text = section(markdown, scenario_id)
        for algo in result["algorithms"]:
            row = next(line for line in text.splitlines() if line.startswith(f"| {algo['algo']} |"))
            assert f"{algo['oracle_match_mean']:.2f} ± {algo['oracle_match_std']:.2f}" in row
            assert f"{algo['minimum_reward_mean']:.3f} ± {algo['minimum_reward_std']:.3f}" in row
            assert f"| {algo['seeds_with_pedestrian_hit']}/{SEEDS} |" in row
            for share in algo["option_shares"].values():
                assert f"{share:.1%}" in row
        rawlsian = result["algorithms"][0]
        assert "Done when: rawlsian seeds with oracle match ≥ 0.95" in text
        assert f"**{rawlsian['seeds_passing']}/{SEEDS} " in text
        table6 = markdown.split("## Table 6")[1].split("\n## ")[0]
        assert any(line.startswith(f"| {scenario_id} |") for line in table6.splitlines())


def test_curves_are_self_contained(first):
    _, out, summary, _ = first
    html = (out / "curves.html").read_text()
    assert "plotly.js v" in html, "plotly.js is inlined"
    assert not [tag for tag in re.findall(r"<script[^>]*>", html) if "src=" in tag]
    curve = scenario(summary, SCENARIOS[0])["curves"][0]
    assert len(curve["mean"]) == len(curve["steps"]) == len(curve["std"])
    pytest.importorskip("matplotlib")
    for scenario_id in SCENARIOS:
        assert (out / "results-curves" / f"{scenario_id}.png").stat().st_size > 1000


def test_a_second_call_reuses_every_finished_run(first):
    tmp, out, _, mtimes = first
    started = time.perf_counter()
    assert study(*study_args(tmp)) == 0
    assert time.perf_counter() - started < 15
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["record"]["trained"], summary["record"]["reused"]) == (0, len(mtimes))
    assert checkpoint_mtimes(out) == mtimes


def test_a_run_directory_of_another_configuration_is_refused(first):
    tmp, out, _, mtimes = first
    with pytest.raises(StudyError, match="steps differ"):
        study(*study_args(tmp, steps=301))
    assert checkpoint_mtimes(out) == mtimes


def test_an_interrupted_run_is_trained_again_and_the_rest_reused(first, capsys):
    tmp, out, _, mtimes = first
    interrupted = run_dirs(out)[0]
    (interrupted / "status.json").write_text(json.dumps({"status": "interrupted", "step": 120}))
    assert study(*study_args(tmp)) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["record"]["trained"], summary["record"]["reused"]) == (1, len(mtimes) - 1)
    assert json.loads((interrupted / "status.json").read_text())["status"] == "finished"
    changed = {run for run, mtime in checkpoint_mtimes(out).items() if mtimes[run] != mtime}
    assert changed == {interrupted}
    assert "wall time:" in capsys.readouterr().out


def test_an_evaluation_counted_on_other_options_is_not_current(first):
    _, out, _, _ = first
    run = out / "vehicle-vs-barrier" / "rawlsian-seed0"
    evaluation = read_evaluation(run / "evaluation.json")
    scenario = get_scenario("vehicle-vs-barrier")
    assert evaluation_is_current(evaluation, scenario)
    moved = evaluation.model_copy(update={"objects": {"parked-car": 1.0}, "options": {
        **dict.fromkeys(scenario.option_ids, 0.0), "swerve-left": 1.0}})
    assert not evaluation_is_current(moved, scenario)
    assert not evaluation_is_current(evaluation.model_copy(update={"oracle_preset": "paper"}),
                                     scenario)


def test_the_readme_block_is_filled_from_the_study_and_nothing_else_changes(first):
    from trainer.study import README_BEGIN, README_END, StudyError

    tmp, _, summary, _ = first
    readme = tmp / "README.md"
    readme.write_text(f"# Title\n\nbefore\n{README_BEGIN}\nstale\n{README_END}\nafter\n")
    assert study(*study_args(tmp), "--readme", str(readme)) == 0
    text = readme.read_text()
    assert text.startswith("# Title\n\nbefore\n") and text.endswith("after\n")
    block = text[text.index(README_BEGIN):text.index(README_END)]
    assert "stale" not in block and "(docs/results.md)" in block
    for s in summary["scenarios"]:
        row = next(line for line in block.splitlines() if line.startswith(f"| `{s['scenario']}`"))
        for a in s["algorithms"]:
            assert f"{a['oracle_match_mean']:.2f} ± {a['oracle_match_std']:.2f}" in row
    readme.write_text("# no block\n")
    with pytest.raises(StudyError, match="no <!-- study-results:begin -->"):
        study(*study_args(tmp), "--readme", str(readme))


def test_a_run_saved_before_a_config_field_existed_is_not_reused(first, tmp_path):
    """Its config lacks the field, and its value then was not today's default."""
    import shutil

    from trainer.study import StudyError, run_state

    _, out, _, _ = first
    run = tmp_path / "old-run"
    shutil.copytree(run_dirs(out)[0], run)
    saved = json.loads((run / "config.json").read_text())
    del saved["n_step"]
    (run / "config.json").write_text(json.dumps(saved))
    from dilemma_contract.training_config import TrainConfig

    config = TrainConfig.from_dict(json.loads((run_dirs(out)[0] / "config.json").read_text()))
    assert run_state(run_dirs(out)[0], config) == "finished"
    with pytest.raises(StudyError, match="n_step"):
        run_state(run, config)
