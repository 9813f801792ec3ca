"""Answer patterns as one integer matrix, for the statistics computed per respondent.

The dashboard gets respondents as counts of answer patterns (a few thousand, however many
people answered), and computes Cohen's kappa of each pattern against every policy and the
scenario x category tables of Fleiss' kappa and Krippendorff's alpha. Done pattern by pattern in
Python that was most of a dashboard poll (about 100 ms of a worker's CPU at 2,000 patterns,
holding up the survey's answers meanwhile); over a matrix of label codes it is a few numpy
operations. The arithmetic is the definitions' (``analysis.kappa``), in the same order, so the
numbers are the same to the last bit (tests/test_pattern_matrix.py).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from backend.analysis import KappaSummary, summarise_kappas

NOT_RATED = -1
"""The code of a scenario a respondent was not asked (or a policy did not decide)."""
ROWS_PER_BLOCK = 4096
"""Patterns compared at once: the expected-agreement step holds patterns x scenarios^2
booleans, so blocks keep it small whatever the study's size."""
Label = Hashable | None


@dataclass(frozen=True)
class PatternMatrix:
    """``codes[p, s]``: pattern p's label in scenario s as an integer (``NOT_RATED`` when
    None); ``counts[p]``: the respondents who gave pattern p. Codes number the labels in the
    order they are first met, pattern by pattern, scenario by scenario."""

    codes: np.ndarray
    counts: np.ndarray
    label_codes: Mapping[tuple[int, Label] | Label, int]
    per_scenario: bool

    @classmethod
    def of(cls, patterns: Mapping[tuple[Label, ...], int], width: int,
           per_scenario: bool = False) -> PatternMatrix:
        """``patterns``: labels, one per scenario, -> respondents. ``per_scenario``: a label
        means something in its own scenario only (options: "straight" in one dilemma is not
        "straight" in another); otherwise labels are shared by every scenario (kinds)."""
        code_of: dict = {}
        rows = [[NOT_RATED if label is None else code_of.setdefault(
                    (s, label) if per_scenario else label, len(code_of))
                 for s, label in enumerate(pattern)] for pattern in patterns]
        codes = np.array(rows, dtype=np.int64).reshape(len(rows), width)
        counts = np.fromiter(patterns.values(), dtype=np.int64, count=len(patterns))
        return cls(codes, counts, code_of, per_scenario)

    @property
    def complete(self) -> np.ndarray:
        """Which patterns rate every scenario."""
        return (self.codes != NOT_RATED).all(axis=1)

    def encode(self, labels: Sequence[Label]) -> np.ndarray:
        """Another rater's labels as codes; a label no pattern holds gets a code of its own,
        equal to no pattern's."""
        unknown = len(self.label_codes)
        out = np.full(len(labels), NOT_RATED, dtype=np.int64)
        for s, label in enumerate(labels):
            if label is not None:
                out[s] = self.label_codes.get((s, label) if self.per_scenario else label, unknown)
        return out

    def kappas(self, rater: Sequence[Label]) -> KappaSummary:
        """Cohen's kappa of every pattern against ``rater`` (a policy's decisions), each over
        the scenarios both rated, weighted by the respondents behind the pattern."""
        policy = self.encode(rater)
        values, weights = [], []
        for start in range(0, len(self.codes), ROWS_PER_BLOCK):
            block = self.codes[start:start + ROWS_PER_BLOCK]
            kappa, defined = _block_kappas(block, policy)
            values.append(kappa[defined])
            weights.append(self.counts[start:start + ROWS_PER_BLOCK][defined])
        if not values:
            return summarise_kappas(np.array([]), np.array([]))
        return summarise_kappas(np.concatenate(values), np.concatenate(weights).astype(float))

    def category_table(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Scenarios x categories: how many respondents chose each category, over the
        patterns ``rows`` selects (all by default); the columns are the categories those
        patterns use, in the order first met. None counts nowhere."""
        codes = self.codes if rows is None else self.codes[rows]
        counts = (self.counts if rows is None else self.counts[rows]).astype(float)
        if not len(codes):
            return np.zeros((0, 0))
        rated = codes.ravel()[codes.ravel() != NOT_RATED]
        used, first = np.unique(rated, return_index=True)
        in_order = used[np.argsort(first)]
        column = np.full(len(self.label_codes), NOT_RATED, dtype=np.int64)
        column[in_order] = np.arange(len(in_order))
        table = np.zeros((codes.shape[1], len(in_order)))
        for s in range(codes.shape[1]):
            answered = codes[:, s] != NOT_RATED
            table[s] = np.bincount(column[codes[answered, s]], weights=counts[answered],
                                   minlength=len(in_order))
        return table


def _block_kappas(codes: np.ndarray, policy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kappa per pattern and whether it is defined: (p_o - p_e) / (1 - p_e) over the
    scenarios both rated, p_e = sum_i #{j : policy_j = x_i} / n^2 (``analysis.kappa``)."""
    both = (codes != NOT_RATED) & (policy != NOT_RATED)
    n = both.sum(axis=1)
    observed_n = ((codes == policy) & both).sum(axis=1)
    matches = (codes[:, :, None] == policy[None, None, :]) & both[:, None, :]
    expected_n = (matches.sum(axis=2) * both).sum(axis=1)
    rated = n > 0
    safe_n = np.where(rated, n, 1)
    observed = observed_n / safe_n
    expected = expected_n / safe_n**2
    chance_is_total = np.abs(expected - 1.0) <= 1e-9 * np.maximum(np.abs(expected), 1.0)
    defined = rated & ~chance_is_total  # as math.isclose(expected, 1.0): kappa undefined
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = (observed - expected) / (1 - expected)
    return kappa, defined
