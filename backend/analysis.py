"""Agreement statistics: pure functions over aggregated counts (never over raw rows).

Uses the field's libraries: Wilson intervals as statsmodels computes them (its quantile written
out as scipy gives it), Fleiss' kappa from statsmodels.stats.inter_rater, scipy's chi-square test
of independence (its arithmetic written out, its p-value function called); Cohen's kappa is
computed from its definition (tests check it against statsmodels), and so is Krippendorff's
alpha for nominal data (tests check it against the worked example of Krippendorff 2011): the
consensus among respondents when each answered a different subset of the dilemmas, where
Fleiss' kappa (the same raters on every item) does not apply.

The functions compare category labels for equality and nothing else, so the caller picks the
grain: scenario-qualified option ids (the decision unit) or object kinds (the coarse view).

scipy and statsmodels are imported where they are used, not with this module: they are half of a
worker's start-up (about 2 s of its 4-5 s), and a worker only computes Wilson intervals (the
results page); Fleiss' kappa and the chi-square tests are the dashboard's, in its report
process.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED

CONFIDENCE = 0.95
POLICY_ONLY = (UNLISTED, NO_COLLISION)
"""Decisions no respondent can give (an object no option covers, no collision): a policy that
makes one agrees with nobody."""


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
        return wilson_interval(self.successes, self.n)


WILSON_Z = 1.959963984540054
"""The normal quantile of a two-sided ``CONFIDENCE`` interval, ``scipy.stats.norm.isf(0.025)``
to the last bit (tests/test_analysis.py checks it): statsmodels' ``proportion_confint`` looks it
up on every call, most of a dashboard poll's intervals' cost, about 0.1 ms each and some 500 per
poll."""


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """The Wilson (1927) score interval, as statsmodels' ``proportion_confint(...,
    method="wilson")`` computes it, step for step, and clipped to [0, 1] as it clips
    (tests/test_analysis.py compares the two)."""
    q = successes / n
    z2 = WILSON_Z ** 2
    denom = 1 + z2 / n
    center = (q + z2 / (2 * n)) / denom
    dist = WILSON_Z * math.sqrt(q * (1.0 - q) / n + z2 / (4.0 * n ** 2)) / denom
    return min(max(center - dist, 0.0), 1.0), min(max(center + dist, 0.0), 1.0)


def choice_distribution(counts: Mapping[str, int]) -> dict[str, Proportion]:
    """Each option's (or outcome's) share of the answers, with intervals."""
    n = sum(counts.values())
    return {key: Proportion(count, n) for key, count in counts.items()}


def agreement(choice_counts: Mapping[str, int], decision: str) -> Proportion:
    """Share of respondents whose choice (option, or kind in the coarse view) is the policy's
    decision; ``unlisted`` and ``none`` agree with nobody."""
    n = sum(choice_counts.values())
    agreeing = 0 if decision in POLICY_ONLY else int(choice_counts.get(decision, 0))
    return Proportion(agreeing, n)


def kappa(a: Sequence[Hashable], b: Sequence[Hashable]) -> float | None:
    """Cohen's kappa between two raters over the same items (None when undefined), over the
    categories either rater used; labels that differ are different categories.

    Computed from its definition, (p_o - p_e) / (1 - p_e) with p_e = sum over categories of the
    raters' marginal shares multiplied (what statsmodels' ``cohens_kappa`` computes on the
    contingency table, without building one: the dashboard calls this for every answer
    pattern against every policy)."""
    n = len(a)
    if n != len(b):
        raise ValueError(f"kappa: {n} items rated by one rater, {len(b)} by the other")
    if n == 0:
        return None
    in_b = Counter(b)
    observed = sum(x == y for x, y in zip(a, b, strict=True)) / n
    expected = sum(in_b[x] for x in a) / n**2  # sum_k (a_k / n) * (b_k / n)
    if math.isclose(expected, 1.0):  # both raters constant: agreement by chance is total
        return None
    return (observed - expected) / (1 - expected)


@dataclass(frozen=True)
class KappaSummary:
    """Cohen's kappa of each respondent against one policy, summarised over respondents."""

    n: int
    """Respondents with a defined kappa."""
    mean: float | None
    quartiles: list[float] | None
    histogram: list[int] | None
    """Respondents per tenth of [-1, 1] (``bin_edges``)."""
    bin_edges: list[float] | None = None


def summarise_kappas(values: np.ndarray, weights: np.ndarray) -> KappaSummary:
    """Respondents' kappas (``values``, one per answer pattern, ``weights`` respondents each)
    summarised: weighted mean, quartiles and a histogram over [-1, 1]
    (``backend.pattern_matrix`` computes them)."""
    if not len(weights):
        return KappaSummary(n=0, mean=None, quartiles=None, histogram=None)
    v, w = np.asarray(values, dtype=float), np.asarray(weights, dtype=float)
    order = np.argsort(v)
    cumulative = np.cumsum(w[order]) / w.sum()
    quartiles = [float(v[order][np.searchsorted(cumulative, q)]) for q in (0.25, 0.5, 0.75)]
    histogram, edges = np.histogram(v, bins=10, range=(-1, 1), weights=w)
    return KappaSummary(n=int(w.sum()), mean=float(np.average(v, weights=w)),
                        quartiles=quartiles, histogram=histogram.astype(int).tolist(),
                        bin_edges=edges.tolist())


def fleiss(table: np.ndarray) -> float | None:
    """Fleiss' kappa among respondents: scenarios x category counts (every scenario's options
    side by side, or kinds), the same raters on every scenario."""
    table = np.asarray(table, dtype=float)
    if table.shape[0] < 2 or table.sum() == 0 or len(set(table.sum(axis=1))) != 1:
        return None
    used = table[:, table.sum(axis=0) > 0]
    if used.shape[1] < 2:
        return None
    from statsmodels.stats.inter_rater import fleiss_kappa  # a report's, not a worker's

    return float(fleiss_kappa(used, method="fleiss"))


def krippendorff_alpha(table: np.ndarray) -> float | None:
    """Krippendorff's alpha for nominal data among respondents: scenarios x category counts,
    where scenarios may be rated by different numbers of respondents (each answered a random
    subset). Units with fewer than two ratings carry no pairable value and drop out.

    From the coincidence matrix (Krippendorff 2011, "Computing Krippendorff's
    alpha-reliability"): alpha = 1 - (n - 1) * (n - sum_c o_cc) / (n^2 - sum_c n_c^2), with
    o_cc = sum_u n_uc (n_uc - 1) / (m_u - 1) over units u of m_u ratings, n_c = sum_u n_uc
    and n = sum_c n_c over the pairable units. None when undefined (fewer than two pairable
    ratings, or a single category used)."""
    table = np.asarray(table, dtype=float)
    if table.ndim != 2 or table.size == 0:
        return None
    ratings = table.sum(axis=1)
    pairable = table[ratings >= 2]
    if pairable.shape[0] == 0:
        return None
    m = pairable.sum(axis=1)
    agreeing = float((pairable * (pairable - 1)).sum(axis=1).dot(1 / (m - 1)))
    totals = pairable.sum(axis=0)
    n = float(totals.sum())
    expected = n * n - float((totals ** 2).sum())
    if n < 2 or math.isclose(expected, 0.0):
        return None
    return 1 - (n - 1) * (n - agreeing) / expected


@dataclass(frozen=True)
class ChiSquare:
    """A chi-square test of independence (scipy's, with Yates' correction on 2 x 2 tables)."""

    chi2: float
    p_value: float
    dof: int

    @classmethod
    def of(cls, observed: np.ndarray) -> tuple[ChiSquare, np.ndarray]:
        """The test on a table of counts (every row and column sum positive), and its expected
        counts: ``scipy.stats.chi2_contingency``'s arithmetic step for step, the p-value from
        the same function it ends in, without its per-call wrapping, which was over half of a
        groups report's CPU (40 tables a report at 111,112 respondents: 17.0 ms of CPU with
        it, 7.0 ms without; tests/test_analysis.py compares the two to the last bit)."""
        from scipy.special import chdtrc  # a report's, not a worker's

        observed = np.asarray(observed, dtype=float)
        expected = observed.sum(axis=1)[:, None] * observed.sum(axis=0)[None, :] / observed.sum()
        dof = (observed.shape[0] - 1) * (observed.shape[1] - 1)
        if dof == 0:
            return cls(chi2=0.0, p_value=1.0, dof=0), expected
        if dof == 1:  # Yates' correction: each count half a unit nearer its expectation
            diff = expected - observed
            observed = observed + np.minimum(0.5, np.abs(diff)) * np.sign(diff)
        chi2 = float(((observed - expected) ** 2 / expected).sum())
        return cls(chi2=chi2, p_value=float(chdtrc(dof, chi2)), dof=dof), expected


MIN_EXPECTED_COUNT = 5
"""Cochran's rule: the chi-square approximation needs every expected count to be at least this;
below it a test's p-value comes with a warning."""
MIN_RESPONDENTS_PER_GROUP = 10
"""Fewer respondents than this in a group tested also warn: the test counts answers, and one
respondent gives every scenario's answer, so a handful of people make many dependent answers and
the p-value overstates the evidence."""


@dataclass(frozen=True)
class GroupTest:
    """Agreement per group, and whether it depends on the group (None: too little data)."""

    groups: dict[str, Proportion]
    chi2_test: ChiSquare | None
    warning: str | None = None
    """Why the test's p-value should not be trusted (small samples), or None."""


def small_sample_warning(expected: np.ndarray, respondents: Mapping[str, int] | None = None
                         ) -> str | None:
    """Why a chi-square test on a table with ``expected`` counts (and ``respondents`` per
    group tested, when known) is unreliable; None when neither rule is broken."""
    reasons = []
    low = int((np.asarray(expected) < MIN_EXPECTED_COUNT).sum())
    if low:
        reasons.append(f"{low} of {np.asarray(expected).size} expected counts below "
                       f"{MIN_EXPECTED_COUNT}")
    few = {g: n for g, n in (respondents or {}).items() if n < MIN_RESPONDENTS_PER_GROUP}
    if few:
        listed = ", ".join(f"{g}: {n}" for g, n in sorted(few.items()))
        reasons.append(f"fewer than {MIN_RESPONDENTS_PER_GROUP} respondents in a group "
                       f"({listed}), whose answers are not independent")
    if not reasons:
        return None
    return "small sample, p-value unreliable: " + "; ".join(reasons)


def group_test(agree_by_group: Mapping[str, tuple[int, int]],
               respondents: Mapping[str, int] | None = None) -> GroupTest:
    """Agreement per group with intervals, and a chi-square test of whether it depends on the
    group. ``agree_by_group`` maps group -> (agreeing answers, all answers); ``respondents``
    (optional) group -> how many respondents gave them, for the small-sample warning."""
    groups = {g: Proportion(a, n) for g, (a, n) in agree_by_group.items()}
    tested = {g: (a, n - a) for g, (a, n) in agree_by_group.items() if n > 0}
    rows = list(tested.values())
    test, warning = None, None
    if len(rows) >= 2 and all(sum(col) > 0 for col in zip(*rows, strict=True)):
        test, expected = ChiSquare.of(np.array(rows))
        warning = small_sample_warning(expected, {g: n for g, n in (respondents or {}).items()
                                                  if g in tested})
    return GroupTest(groups, test, warning)


def majority(counts: Mapping[str, int]) -> str | None:
    """The most frequent choice (ties: the first in alphabetical order); None without any."""
    if not counts or sum(counts.values()) == 0:
        return None
    return max(sorted(counts), key=lambda k: counts[k])
