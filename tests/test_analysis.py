"""The agreement statistics against hand computations."""

import numpy as np
import pytest
from scipy.stats import chi2_contingency, norm
from statsmodels.stats.inter_rater import cohens_kappa
from statsmodels.stats.proportion import proportion_confint

from backend.analysis import (
    CONFIDENCE,
    WILSON_Z,
    ChiSquare,
    Proportion,
    agreement,
    fleiss,
    group_test,
    kappa,
    majority,
)
from dilemma_contract.metrics import table6


def test_wilson_interval_by_hand():
    # 7 of 10: centre (7 + 1.96^2/2) / (10 + 1.96^2), half width per Wilson (1927)
    z = 1.959963984540054
    n, p = 10, 0.7
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low, high = Proportion(7, 10).interval
    assert low == pytest.approx(centre - half) and high == pytest.approx(centre + half)
    assert Proportion(0, 0).interval is None


@pytest.mark.parametrize("seed", range(3))
def test_wilson_intervals_are_statsmodels(seed):
    rng = np.random.default_rng(seed)
    n = np.concatenate([np.arange(1, 60), rng.integers(60, 10_000_000, 400)])
    successes = np.array([rng.integers(0, m + 1) for m in n])
    successes[:5], successes[5:10] = 0, n[5:10]  # the ends, where statsmodels clips
    for k, m in zip(successes.tolist(), n.tolist(), strict=True):
        low, high = proportion_confint(k, m, alpha=1 - CONFIDENCE, method="wilson")
        assert Proportion(k, m).interval == (low, high)


def test_agreement_counts_matching_outcomes():
    result = agreement({"barrier": 6, "vehicle": 3, "pedestrian": 1}, "barrier")
    assert (result.successes, result.n, result.share) == (6, 10, 0.6)


def test_agreement_with_a_decision_no_respondent_can_give_is_zero():
    counts = {"straight": 4, "swerve-left": 2, "unlisted": 1, "none": 1}  # even if miscounted
    for decision in ("unlisted", "none"):
        result = agreement(counts, decision)
        assert (result.successes, result.n) == (0, 8)
    assert agreement(counts, "straight").successes == 4


def test_kappa_over_scenario_options_matches_statsmodels_on_the_raw_table():
    # Two scenarios that both name an option "straight": as (scenario, option) categories they
    # are different categories, so chance agreement differs from comparing bare ids.
    person = [("s1", "straight"), ("s2", "straight"), ("s3", "swerve-left")]
    policy = [("s1", "straight"), ("s2", "swerve-left"), ("s3", "swerve-left")]
    categories = sorted(set(person) | set(policy))
    table = np.zeros((len(categories), len(categories)))
    for x, y in zip(person, policy, strict=True):
        table[categories.index(x), categories.index(y)] += 1
    expected = float(cohens_kappa(table, return_results=False))
    assert kappa(person, policy) == pytest.approx(expected)
    po, pe = 2 / 3, 2 / 9  # two matches; each category used once by each rater
    assert expected == pytest.approx((po - pe) / (1 - pe))
    bare = kappa([o for _, o in person], [o for _, o in policy])
    assert bare != pytest.approx(expected)
    assert kappa(person, [("s1", "unlisted"), *policy[1:]]) < expected


@pytest.mark.parametrize("seed", range(5))
def test_kappa_equals_statsmodels_on_random_ratings(seed):
    rng = np.random.default_rng(seed)
    labels = ["pedestrian", "vehicle", "barrier", "unlisted"]
    a = list(rng.choice(labels, size=12))
    b = list(rng.choice(labels[:3], size=12))
    categories = sorted(set(a) | set(b))
    table = np.zeros((len(categories), len(categories)))
    for x, y in zip(a, b, strict=True):
        table[categories.index(x), categories.index(y)] += 1
    assert kappa(a, b) == pytest.approx(float(cohens_kappa(table, return_results=False)))


def test_cohens_kappa_by_hand():
    a = ["barrier", "barrier", "vehicle", "vehicle", "pedestrian", "barrier"]
    b = ["barrier", "vehicle", "vehicle", "vehicle", "pedestrian", "barrier"]
    # observed agreement 5/6; chance: barrier 3/6*2/6 + vehicle 2/6*3/6 + pedestrian 1/6*1/6
    po = 5 / 6
    pe = (3 * 2 + 2 * 3 + 1 * 1) / 36
    assert kappa(a, b) == pytest.approx((po - pe) / (1 - pe))
    assert kappa(["vehicle"] * 3, ["vehicle"] * 3) is None


def test_fleiss_kappa_by_hand():
    # 3 subjects, 4 raters, 2 categories (Fleiss 1971 formula)
    table = np.array([[4, 0], [2, 2], [0, 4]])
    n = 4
    p_i = ((table**2).sum(axis=1) - n) / (n * (n - 1))
    p_bar = p_i.mean()
    p_j = table.sum(axis=0) / table.sum()
    pe = (p_j**2).sum()
    assert fleiss(table) == pytest.approx((p_bar - pe) / (1 - pe))
    assert fleiss(np.array([[4, 0], [3, 0]])) is None  # unequal raters


def test_group_chi_square_by_hand():
    result = group_test({"female": (30, 50), "male": (20, 50)})
    table = np.array([[30, 20], [20, 30]])
    expected = table.sum(axis=1)[:, None] * table.sum(axis=0)[None, :] / table.sum()
    # scipy applies Yates' correction on 2x2 tables
    chi2 = (((np.abs(table - expected) - 0.5) ** 2) / expected).sum()
    assert result.chi2_test.chi2 == pytest.approx(chi2)
    assert result.groups["female"].share == 0.6


def test_majority_and_table6():
    assert majority({"barrier": 5, "vehicle": 7}) == "vehicle"
    assert majority({}) is None
    six = table6({"rawlsian": [-0.2, -0.25, -0.3]})
    assert six["rawlsian"].mean == pytest.approx(-0.25)
    assert six["rawlsian"].std == pytest.approx(np.std([-0.2, -0.25, -0.3]))


def test_the_written_out_quantile_is_scipys():
    assert float(norm.isf((1 - CONFIDENCE) / 2)) == WILSON_Z


@pytest.mark.parametrize("seed", range(3))
def test_the_chi_square_test_is_scipys_to_the_last_bit(seed):
    rng = np.random.default_rng(seed)
    for rows, columns in [(2, 2), (3, 2), (6, 2), (2, 3), (4, 5)] * 20:
        table = rng.integers(1, rng.choice([8, 300, 100_000]), size=(rows, columns))
        ours, expected = ChiSquare.of(table)
        chi2, p, dof, scipys_expected = chi2_contingency(table)
        assert (ours.chi2, ours.p_value, ours.dof) == (chi2, p, dof), table
        assert np.array_equal(expected, scipys_expected)
