"""The pattern matrix's statistics against their definitions computed pattern by pattern."""

import random

import numpy as np
import pytest

from backend.analysis import kappa, krippendorff_alpha, summarise_kappas
from backend.pattern_matrix import ROWS_PER_BLOCK, PatternMatrix

OPTIONS = ("straight", "left", "right", "brake")
KINDS = ("pedestrian", "vehicle", "barrier")


def one_by_one(patterns: dict, rater: tuple):
    """Cohen's kappa per pattern with ``analysis.kappa``, the definition, in pattern order."""
    values, weights = [], []
    for pattern, count in patterns.items():
        both = [(x, y) for x, y in zip(pattern, rater, strict=True)
                if x is not None and y is not None]
        value = kappa([x for x, _ in both], [y for _, y in both])
        if value is not None:
            values.append(value)
            weights.append(count)
    return summarise_kappas(np.array(values), np.array(weights))


def table_by_hand(patterns: dict) -> np.ndarray:
    """Scenario x category counts, categories in the order first met."""
    columns = {label: j for j, label in enumerate(dict.fromkeys(
        label for pattern in patterns for label in pattern if label is not None))}
    width = len(next(iter(patterns))) if patterns else 0
    table = np.zeros((width, len(columns)))
    for pattern, count in patterns.items():
        for i, label in enumerate(pattern):
            if label is not None:
                table[i, columns[label]] += count
    return table


def random_patterns(rng: random.Random, labels: tuple, width: int, n: int, skip: float) -> dict:
    patterns = {}
    for _ in range(n):
        pattern = tuple(None if rng.random() < skip else rng.choice(labels)
                        for _ in range(width))
        if any(p is not None for p in pattern):
            patterns[pattern] = patterns.get(pattern, 0) + rng.randint(1, 50)
    return patterns


def qualified(patterns: dict) -> dict:
    """Option labels as the definition must see them: (scenario, option)."""
    return {tuple(None if p is None else (s, p) for s, p in enumerate(pattern)): n
            for pattern, n in patterns.items()}


@pytest.mark.parametrize("seed", range(6))
def test_kappas_are_the_definitions_to_the_last_bit(seed):
    rng = random.Random(seed)
    width = rng.randint(2, 9)
    patterns = random_patterns(rng, OPTIONS, width, rng.randint(1, 3000), skip=0.2)
    rater = tuple(None if rng.random() < 0.15 else rng.choice((*OPTIONS, "unlisted"))
                  for _ in range(width))
    matrix = PatternMatrix.of(patterns, width, per_scenario=True)
    expected = one_by_one(qualified(patterns),
                          tuple(None if y is None else (s, y) for s, y in enumerate(rater)))
    assert matrix.kappas(rater) == expected
    kinds = random_patterns(rng, KINDS, width, 500, skip=0.1)
    rater = tuple(rng.choice(KINDS) for _ in range(width))
    assert PatternMatrix.of(kinds, width).kappas(rater) == one_by_one(kinds, rater)


def test_kappas_weight_patterns_and_skip_undefined_ones():
    policy = ("vehicle", "barrier", "vehicle")
    patterns = {("vehicle", "barrier", "vehicle"): 3, ("barrier", "vehicle", "barrier"): 1,
                ("vehicle", None, None): 5}  # one rating each: kappa undefined, left out
    result = PatternMatrix.of(patterns, 3).kappas(policy)
    assert result.n == 4
    assert result.mean == pytest.approx((3 * 1.0 + kappa(("barrier", "vehicle", "barrier"),
                                                          policy)) / 4)
    assert PatternMatrix.of(patterns, 3).kappas((None, None, None)).n == 0


def test_blocks_give_what_one_pass_gives():
    rng = random.Random(7)
    patterns = random_patterns(rng, OPTIONS, 8, 3 * ROWS_PER_BLOCK, skip=0.3)
    assert len(patterns) > ROWS_PER_BLOCK  # more than one block
    rater = tuple(rng.choice(OPTIONS) for _ in range(8))
    assert (PatternMatrix.of(patterns, 8, per_scenario=True).kappas(rater)
            == one_by_one(qualified(patterns), tuple(enumerate(rater))))


@pytest.mark.parametrize("seed", range(4))
def test_category_tables_are_counted_as_by_hand(seed):
    rng = random.Random(seed)
    width = rng.randint(2, 8)
    patterns = random_patterns(rng, OPTIONS, width, 800, skip=0.25)
    matrix = PatternMatrix.of(patterns, width, per_scenario=True)
    labelled = qualified(patterns)
    assert np.array_equal(matrix.category_table(), table_by_hand(labelled))
    full = {p: n for p, n in labelled.items() if None not in p}
    assert np.array_equal(matrix.category_table(matrix.complete), table_by_hand(full))
    assert krippendorff_alpha(matrix.category_table()) == krippendorff_alpha(
        table_by_hand(labelled))


def test_no_patterns():
    matrix = PatternMatrix.of({}, 8, per_scenario=True)
    assert matrix.category_table().shape == (0, 0)
    assert matrix.kappas(("straight",) * 8).n == 0
    assert not matrix.complete.any()
