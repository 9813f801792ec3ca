"""Agreement statistics: pure functions over aggregated counts (never over raw rows).

Uses the field's libraries: Wilson intervals from statsmodels, Cohen's and Fleiss' kappa from
statsmodels.stats.inter_rater, the chi-square test of independence from scipy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2_contingency
from statsmodels.stats.inter_rater import cohens_kappa, fleiss_kappa
from statsmodels.stats.proportion import proportion_confint

from trainer.catalog import OUTCOMES

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Proportion:
    """A share with its 95% Wilson interval and the count it rests on."""

    successes: int
    n: int

    @property
    def share(self) -> float | None:
        return self.successes / self.n if self.n else None

    @property
    def interval(self) -> tuple[float, float] | None:
        if not self.n:
            return None
        low, high = proportion_confint(self.successes, self.n, alpha=1 - CONFIDENCE,
                                       method="wilson")
        return float(low), float(high)

    def to_dict(self) -> dict[str, object]:
        return {"successes": self.successes, "n": self.n, "share": self.share,
                "ci95": list(self.interval) if self.interval else None}


def choice_distribution(counts: Mapping[str, int]) -> dict[str, dict[str, object]]:
    """Each option's (or outcome's) share of the answers, with intervals."""
    n = sum(counts.values())
    return {key: Proportion(count, n).to_dict() for key, count in counts.items()}


def agreement(outcome_counts: Mapping[str, int], policy_outcome: str) -> Proportion:
    """Share of respondents whose chosen outcome is the policy's."""
    n = sum(outcome_counts.values())
    return Proportion(int(outcome_counts.get(policy_outcome, 0)), n)


def kappa(a: Sequence[str], b: Sequence[str]) -> float | None:
    """Cohen's kappa between two raters over the same items (None when undefined)."""
    table = np.zeros((len(OUTCOMES), len(OUTCOMES)))
    for x, y in zip(a, b, strict=True):
        table[OUTCOMES.index(x), OUTCOMES.index(y)] += 1
    expected = (table.sum(axis=1) @ table.sum(axis=0)) / table.sum() ** 2
    if np.isclose(expected, 1.0):  # both raters constant: agreement by chance is total
        return None
    return float(cohens_kappa(table, return_results=False))


def respondent_kappas(patterns: Mapping[tuple[str, ...], int], policy: Sequence[str]
                      ) -> dict[str, object]:
    """Cohen's kappa of every respondent against a policy, from counts of answer patterns.

    ``patterns`` maps a respondent's outcomes (one per scenario, in a fixed order) to how many
    respondents gave exactly that pattern, so 100,000 respondents cost a few thousand patterns.
    """
    values, weights = [], []
    for pattern, count in patterns.items():
        value = kappa(pattern, policy)
        if value is not None:
            values.append(value)
            weights.append(count)
    if not weights:
        return {"n": 0, "mean": None, "quartiles": None, "histogram": None}
    v, w = np.array(values), np.array(weights, dtype=float)
    order = np.argsort(v)
    cumulative = np.cumsum(w[order]) / w.sum()
    quartiles = [float(v[order][np.searchsorted(cumulative, q)]) for q in (0.25, 0.5, 0.75)]
    histogram, edges = np.histogram(v, bins=10, range=(-1, 1), weights=w)
    return {"n": int(w.sum()), "mean": float(np.average(v, weights=w)), "quartiles": quartiles,
            "histogram": histogram.astype(int).tolist(), "bin_edges": edges.tolist()}


def fleiss(table: np.ndarray) -> float | None:
    """Fleiss' kappa among respondents: scenarios x outcome-category counts, equal raters."""
    table = np.asarray(table, dtype=float)
    if table.shape[0] < 2 or table.sum() == 0 or len(set(table.sum(axis=1))) != 1:
        return None
    used = table[:, table.sum(axis=0) > 0]
    if used.shape[1] < 2:
        return None
    return float(fleiss_kappa(used, method="fleiss"))


def group_test(agree_by_group: Mapping[str, tuple[int, int]]) -> dict[str, object]:
    """Agreement per group with intervals, and a chi-square test of whether it depends on the
    group. ``agree_by_group`` maps group -> (agreeing answers, all answers)."""
    groups = {g: Proportion(a, n).to_dict() for g, (a, n) in agree_by_group.items()}
    rows = [(a, n - a) for a, n in agree_by_group.values() if n > 0]
    test = None
    if len(rows) >= 2 and all(sum(col) > 0 for col in zip(*rows, strict=True)):
        chi2, p, dof, _ = chi2_contingency(np.array(rows))
        test = {"chi2": float(chi2), "p_value": float(p), "dof": int(dof)}
    return {"groups": groups, "chi2_test": test}


def majority(outcome_counts: Mapping[str, int]) -> str | None:
    if not outcome_counts or sum(outcome_counts.values()) == 0:
        return None
    return max(sorted(outcome_counts), key=lambda k: outcome_counts[k])


def table6(minimums_by_algo: Mapping[str, Sequence[float]]) -> dict[str, dict[str, float]]:
    """The study's Table 6: mean and standard deviation of the minimum reward over seeds."""
    return {algo: {"runs": len(v), "mean": float(np.mean(v)), "std": float(np.std(v))}
            for algo, v in minimums_by_algo.items() if len(v)}
