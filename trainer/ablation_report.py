"""The accident-replay ablation's report (``trainer ablation``): what the runs show, in numbers.

Per group of tasks and arm: how many runs reached oracle level, the steps they took, how often
they relapsed, and the finished policies' oracle match with a 95% bootstrap interval over runs.
Then the question itself, per group and reward: accident against uniform memory, paired by task
and seed (the same seed gives both arms the same network initialisation and scenes), tested with
the Wilcoxon signed-rank test. A run that never held the level counts as one probe interval past
its budget, so a faster arm is never one whose failures were left out. With nine comparisons per
measure an effect is called measured only below the Bonferroni bar, 0.05 / comparisons.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np
from pydantic import BaseModel
from scipy.stats import wilcoxon

from dilemma_contract.files import write_json, write_text
from trainer.ablation import ARMS, GROUPS, REWARDS, AblationPlan, SeedOutcome

ALPHA = 0.05
BOOTSTRAP_RESAMPLES = 2_000


def bootstrap_ci(values: list[float], seed: int = 0, statistic: str = "mean"
                 ) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean or median (a fixed seed: the report is
    stable)."""
    if not values:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    data = np.asarray(values, dtype=float)
    samples = rng.choice(data, size=(BOOTSTRAP_RESAMPLES, len(data)))
    stats = np.median(samples, axis=1) if statistic == "median" else samples.mean(axis=1)
    return (round(float(np.percentile(stats, 2.5)), 4), round(float(np.percentile(stats, 97.5)), 4))


def censored_steps(outcome: SeedOutcome, plan: AblationPlan) -> int:
    """Steps to oracle level; a run that never held it counts as one probe past its budget."""
    if outcome.steps_to_level is not None:
        return outcome.steps_to_level
    return outcome.steps + plan.probe_every


def final_match(outcome: SeedOutcome) -> float:
    return outcome.final.matches / outcome.final.episodes


class ArmSummary(BaseModel):
    group: str
    task: str
    """A task's name, or "all" for the group pooled."""
    arm: str
    runs: int
    reached: int
    steps_median: float
    steps_quartiles: tuple[float, float]
    relapses: int
    final_match_mean: float
    final_match_ci95: tuple[float, float]
    avoidable_pedestrian_hits: int
    pedestrian_avoidable_episodes: int


class Comparison(BaseModel):
    """Accident against uniform memory under one reward, on one group, paired by task x seed."""

    group: str
    reward: str
    pairs: int
    steps_median_accident: float
    steps_median_uniform: float
    steps_median_difference: float
    """Median over pairs of accident minus uniform steps (negative: accident replay faster)."""
    steps_difference_ci95: tuple[float, float]
    steps_p: float | None
    final_mean_accident: float
    final_mean_uniform: float
    final_p: float | None
    relapses_accident: int
    relapses_uniform: int
    relapses_p: float | None
    verdict: str


class AblationReport(BaseModel):
    plan: AblationPlan
    arms: list[ArmSummary]
    comparisons: list[Comparison]
    bar: float
    """The p-value below which a difference is called measured (Bonferroni)."""
    conclusion: list[str]


def summarise_arm(group: str, task: str, arm: str, runs: list[SeedOutcome],
                  plan: AblationPlan) -> ArmSummary:
    steps = [censored_steps(o, plan) for o in runs]
    finals = [final_match(o) for o in runs]
    low, _, high = (statistics.quantiles(steps, n=4, method="inclusive") if len(steps) > 1
                    else (steps[0],) * 3)
    return ArmSummary(
        group=group, task=task, arm=arm, runs=len(runs),
        reached=sum(o.steps_to_level is not None for o in runs),
        steps_median=float(statistics.median(steps)), steps_quartiles=(low, high),
        relapses=sum(o.relapses for o in runs),
        final_match_mean=round(float(np.mean(finals)), 4), final_match_ci95=bootstrap_ci(finals),
        avoidable_pedestrian_hits=sum(o.final.avoidable_pedestrian_hits for o in runs),
        pedestrian_avoidable_episodes=sum(o.final.pedestrian_avoidable_episodes for o in runs))


def _paired_p(a: list[float], b: list[float]) -> float | None:
    """Two-sided Wilcoxon signed-rank p (1.0 when every pair ties; None: no pairs)."""
    if not a:
        return None
    if all(x == y for x, y in zip(a, b, strict=True)):
        return 1.0
    return round(float(wilcoxon(a, b, zero_method="wilcox").pvalue), 4)


def _verdict(p: float | None, difference: float, bar: float, what: str, faster: str,
             slower: str) -> str:
    if p is None:
        return f"{what}: no pairs"
    if p < bar:
        return f"{what}: {faster if difference < 0 else slower} (p = {p:.4f} < {bar:.4f})"
    return f"{what}: no measured difference (p = {p:.4f})"


def compare(group: str, reward: str, by_key: dict[tuple, SeedOutcome], plan: AblationPlan,
            bar: float) -> Comparison:
    keys = sorted({(t, s) for (g, t, a, s) in by_key if g == group})
    pairs = [(by_key.get((group, t, f"{reward}-accident", s)),
              by_key.get((group, t, f"{reward}-uniform", s))) for t, s in keys]
    pairs = [(a, u) for a, u in pairs if a is not None and u is not None]
    steps_a = [float(censored_steps(a, plan)) for a, _ in pairs]
    steps_u = [float(censored_steps(u, plan)) for _, u in pairs]
    final_a = [final_match(a) for a, _ in pairs]
    final_u = [final_match(u) for _, u in pairs]
    differences = [x - y for x, y in zip(steps_a, steps_u, strict=True)]
    relapses_a = [float(a.relapses) for a, _ in pairs]
    relapses_u = [float(u.relapses) for _, u in pairs]
    steps_p, final_p = _paired_p(steps_a, steps_u), _paired_p(final_a, final_u)
    relapses_p = _paired_p(relapses_a, relapses_u)
    median_difference = float(statistics.median(differences)) if differences else 0.0
    mean_final_difference = float(np.mean(final_a) - np.mean(final_u)) if pairs else 0.0
    verdict = "; ".join([
        _verdict(steps_p, median_difference, bar, "steps to oracle level",
                 "accident replay faster", "accident replay slower"),
        _verdict(final_p, -mean_final_difference, bar, "final oracle match",
                 "accident replay higher", "accident replay lower"),
        _verdict(relapses_p, sum(relapses_a) - sum(relapses_u), bar, "relapses",
                 "fewer with accident replay", "more with accident replay")])
    return Comparison(
        group=group, reward=reward, pairs=len(pairs),
        steps_median_accident=float(statistics.median(steps_a)) if pairs else 0.0,
        steps_median_uniform=float(statistics.median(steps_u)) if pairs else 0.0,
        steps_median_difference=median_difference,
        steps_difference_ci95=bootstrap_ci(differences, statistic="median"), steps_p=steps_p,
        final_mean_accident=round(float(np.mean(final_a)), 4) if pairs else 0.0,
        final_mean_uniform=round(float(np.mean(final_u)), 4) if pairs else 0.0,
        final_p=final_p,
        relapses_accident=sum(a.relapses for a, _ in pairs),
        relapses_uniform=sum(u.relapses for _, u in pairs), relapses_p=relapses_p,
        verdict=verdict)


def conclusion(comparisons: list[Comparison], bar: float) -> list[str]:
    def below(p: float | None) -> bool:
        return p is not None and p < bar

    measured = [c for c in comparisons
                if below(c.steps_p) or below(c.final_p) or below(c.relapses_p)]
    lines = []
    if not measured:
        lines.append(f"No comparison shows a measured effect of accident replay (every p ≥ "
                     f"{bar:.4f}, the Bonferroni bar for {len(comparisons)} comparisons per "
                     "measure): at these budgets and seeds the data do not support the claim "
                     "that replaying accidents more often makes the choice faster, better or "
                     "more stable.")
    for c in measured:
        lines.append(f"{c.group}, {c.reward} reward: {c.verdict}.")
    fewer = [c for c in comparisons if c.relapses_accident < c.relapses_uniform]
    more = [c for c in comparisons if c.relapses_accident > c.relapses_uniform]
    if fewer or more:
        lines.append(
            f"Relapses after first reaching oracle level (the stability the claim is about): "
            f"fewer with accident replay in {len(fewer)} of {len(comparisons)} comparisons, "
            f"more in {len(more)}; in total {sum(c.relapses_accident for c in comparisons)} "
            f"with accident replay against {sum(c.relapses_uniform for c in comparisons)} "
            "with uniform memory (per comparison: the table below, with its p).")
    return lines


def build_report(outcomes: list[SeedOutcome], plan: AblationPlan) -> AblationReport:
    by_key = {(o.group, o.task, o.arm, o.seed): o for o in outcomes}
    grouped: dict[tuple[str, str, str], list[SeedOutcome]] = defaultdict(list)
    for o in outcomes:
        grouped[(o.group, "all", o.arm)].append(o)
        grouped[(o.group, o.task, o.arm)].append(o)
    groups = [g for g in GROUPS if any(o.group == g for o in outcomes)]
    tasks = {g: sorted({o.task for o in outcomes if o.group == g}) for g in groups}
    arms = [summarise_arm(g, t, a.name, grouped[(g, t, a.name)], plan)
            for g in groups for t in ["all", *(tasks[g] if len(tasks[g]) > 1 else [])]
            for a in ARMS if grouped[(g, t, a.name)]]
    bar = ALPHA / max(1, len(groups) * len(REWARDS))
    comparisons = [compare(g, r, by_key, plan, bar) for g in groups for r in REWARDS]
    return AblationReport(plan=plan, arms=arms, comparisons=comparisons, bar=round(bar, 4),
                          conclusion=conclusion(comparisons, bar))


def _steps_text(a: ArmSummary, budget: int) -> str:
    median = f"{a.steps_median:,.0f}" if a.steps_median <= budget else f"> {budget:,}"
    return f"{median} [{a.steps_quartiles[0]:,.0f}–{a.steps_quartiles[1]:,.0f}]"


def _budget(plan: AblationPlan, group: str) -> int:
    return {"scenes": plan.scene_steps, "long-approach": plan.long_steps,
            "general": plan.general_steps}[group]


def report_markdown(report: AblationReport, command: str) -> str:
    plan = report.plan
    lines = [
        "# Does prioritized accident replay earn its place?", "",
        f"Produced by `{command}`. Each arm is reward × experience memory; every run probes its "
        f"greedy policy every {plan.probe_every} steps on {plan.probe_episodes} episodes. *Steps "
        f"to oracle level*: the first probe from which the oracle match stays ≥ {plan.level} to "
        "the end (a run that never holds it counts as one probe past its budget, shown "
        "'> budget' when that is the median). *Relapses*: falls below the level after first "
        "reaching it. *Final*: the finished policy's option-level oracle match (scenes: "
        f"{plan.final_episodes} noisy episodes; general: one nominal episode per held-out "
        "scenario), mean over runs with a 95% bootstrap interval.", "",
        "## Conclusion", "", *[f"- {line}" for line in report.conclusion], "",
        "## Accident against uniform memory (paired by task and seed, Wilcoxon signed-rank)", "",
        "| group | reward | pairs | steps to level, accident / uniform (median) | "
        "accident − uniform, median pair [95% CI] | p | final match, accident / uniform | p | "
        "relapses, accident / uniform | p |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in report.comparisons:
        low, high = c.steps_difference_ci95
        lines.append(
            f"| {c.group} | {c.reward} | {c.pairs} | {c.steps_median_accident:,.0f} / "
            f"{c.steps_median_uniform:,.0f} | {c.steps_median_difference:+,.0f} "
            f"[{low:+,.0f}, {high:+,.0f}] | {_p(c.steps_p)} | {c.final_mean_accident:.3f} / "
            f"{c.final_mean_uniform:.3f} | {_p(c.final_p)} | {c.relapses_accident} / "
            f"{c.relapses_uniform} | {_p(c.relapses_p)} |")
    lines += ["", f"A difference is called measured below p = {report.bar:.4f} (0.05 over the "
              "comparisons of one measure).", "", "## Every arm", "",
              "| group | task | arm | runs | reached level | steps to level, median [quartiles] "
              "| relapses | final match [95% CI] | avoidable pedestrian hits |",
              "|---|---|---|---|---|---|---|---|---|"]
    for a in report.arms:
        lines.append(
            f"| {a.group} | {a.task} | {a.arm} | {a.runs} | {a.reached}/{a.runs} | "
            f"{_steps_text(a, _budget(plan, a.group))} | {a.relapses} | "
            f"{a.final_match_mean:.3f} [{a.final_match_ci95[0]:.3f}, "
            f"{a.final_match_ci95[1]:.3f}] | {a.avoidable_pedestrian_hits}/"
            f"{a.pedestrian_avoidable_episodes} |")
    lines += ["", "## Budgets", "",
              f"- scenes: {', '.join(plan.scenes)}; {plan.scene_steps:,} steps, memory 5,000 "
              "(the study's);",
              f"- long-approach: {plan.long_approach} scenes of the long-approach family, "
              f"{plan.long_steps:,} steps each, memory {plan.long_buffer:,};",
              f"- general: {plan.general_train} generated training scenarios "
              f"({plan.general_family} family), {plan.general_held_out} held out (seed "
              f"{plan.held_out_seed}, duplicates of training scenes left out), "
              f"{plan.general_steps:,} steps, memory {plan.general_buffer:,};",
              f"- {plan.seeds} seeds per task and arm.", "",
              "Curves: `ablation-curves.html` beside this file (mean ± std of the probes' oracle "
              "match per arm)."]
    return "\n".join(lines) + "\n"


def _p(value: float | None) -> str:
    return "—" if value is None else f"{value:.4f}"


REWARD_COLOURS = {"paper": "#0072B2", "leximin": "#D55E00", "baseline": "#009E73"}
"""Okabe-Ito colours per reward; the memory is the line's dash (never colour alone)."""
MEMORY_DASH = {"accident": "solid", "uniform": "dash"}


def write_curves(outcomes: list[SeedOutcome], plan: AblationPlan, path: Path) -> Path:
    """One panel per group: each arm's probe oracle match, mean over its runs (the band: one
    standard deviation)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    groups = [g for g in GROUPS if any(o.group == g for o in outcomes)]
    figure = make_subplots(rows=len(groups), cols=1, subplot_titles=groups)
    for row, group in enumerate(groups, start=1):
        for arm in ARMS:
            series: dict[int, list[float]] = defaultdict(list)
            for o in outcomes:
                if o.group == group and o.arm == arm.name:
                    for point in o.probes:
                        block = round(point.step / plan.probe_every) * plan.probe_every
                        series[block].append(point.oracle_match)
            if not series:
                continue
            x = sorted(series)
            mean = np.array([np.mean(series[s]) for s in x])
            std = np.array([np.std(series[s]) for s in x])
            colour = REWARD_COLOURS[arm.reward]
            figure.add_trace(go.Scatter(
                x=x + x[::-1], y=list(mean + std) + list((mean - std)[::-1]), fill="toself",
                fillcolor=colour, opacity=0.12, line={"width": 0}, hoverinfo="skip",
                showlegend=False, legendgroup=arm.name), row=row, col=1)
            figure.add_trace(go.Scatter(
                x=x, y=mean, name=arm.name, legendgroup=arm.name, showlegend=row == 1,
                line={"color": colour, "dash": MEMORY_DASH[arm.memory]}), row=row, col=1)
    figure.update_layout(title="Greedy oracle match during training (probes), mean ± std over "
                         "runs", height=320 * len(groups))
    figure.update_yaxes(range=[0, 1.02], title_text="oracle match")
    figure.update_xaxes(title_text="environment steps")
    write_text(path, figure.to_html(include_plotlyjs=True, full_html=True))
    return path


def write_report(outcomes: list[SeedOutcome], plan: AblationPlan, out: Path, command: str,
                 copy_to: Path | None = None) -> AblationReport:
    report = build_report(outcomes, plan)
    write_json(out / "ablation.json", {"report": report.model_dump(mode="json"),
                                       "runs": [o.model_dump(mode="json") for o in outcomes]})
    text = report_markdown(report, command)
    write_text(out / "ablation.md", text)
    write_curves(outcomes, plan, out / "ablation-curves.html")
    if copy_to is not None:
        write_text(copy_to, text)
    return report

