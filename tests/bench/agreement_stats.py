"""The dashboard's per-respondent statistics: Cohen's kappa of every answer pattern against
every policy and the two category tables (Fleiss, Krippendorff), over the patterns of a study's
respondents, computed over one integer matrix (``backend.pattern_matrix``, ours) against the
same definitions pattern by pattern (the reference, what the dashboard ran before).
Interleaved pairs, in process, CPU time.

    .venv/bin/python tests/bench/agreement_stats.py [--respondents 111112] [--policies 8]
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from backend.pattern_matrix import PatternMatrix
from dilemma_contract.catalog import default_catalog
from tests.bench.interleaved import interleaved
from tests.test_pattern_matrix import one_by_one, qualified, table_by_hand

FLOOR = 1.0
"""No floor of the issue's: ours must not be slower than what it replaced."""


OPTIONS = [[o.id for o in s.options] for s in default_catalog().values()]
"""Each dilemma's option ids, in the catalog's order."""


def study_patterns(respondents: int, seed: int = 0) -> dict[tuple[str, ...], int]:
    """Whole answer patterns of ``respondents`` choosing at random, as the dashboard bench's
    seed does: (options, one per dilemma) -> respondents."""
    rng = random.Random(seed)
    patterns: dict[tuple[str, ...], int] = {}
    for _ in range(respondents):
        pattern = tuple(rng.choice(ids) for ids in OPTIONS)
        patterns[pattern] = patterns.get(pattern, 0) + 1
    return patterns


def reports_per_s(compute, repeats: int = 3) -> float:
    """Reports computed per CPU second, over ``repeats`` reports."""
    started = time.process_time()
    for _ in range(repeats):
        compute()
    return repeats / (time.process_time() - started)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--respondents", type=int, default=111_112)
    parser.add_argument("--policies", type=int, default=8)
    parser.add_argument("--pairs", type=int, default=5)
    args = parser.parse_args()
    patterns, width = study_patterns(args.respondents), len(OPTIONS)
    rng = random.Random(1)
    policies = [tuple(rng.choice(ids) for ids in OPTIONS) for _ in range(args.policies)]

    def ours() -> None:
        matrix = PatternMatrix.of(patterns, width, per_scenario=True)
        for policy in policies:
            matrix.kappas(policy)
        matrix.category_table(matrix.complete)
        matrix.category_table()

    labelled = qualified(patterns)

    def pattern_by_pattern() -> None:
        for policy in policies:
            one_by_one(labelled, tuple(enumerate(policy)))
        table_by_hand({p: n for p, n in labelled.items() if None not in p})
        table_by_hand(labelled)

    comparison = interleaved(
        f"The per-respondent statistics of one agreement report: {len(patterns):,} answer "
        f"patterns of {args.respondents:,} respondents, {width} dilemmas, {args.policies} "
        "policies", "reports/s (CPU)",
        ("one matrix", lambda: reports_per_s(ours)),
        ("pattern by pattern", lambda: reports_per_s(pattern_by_pattern)), pairs=args.pairs)
    print(comparison.report(FLOOR))


if __name__ == "__main__":
    main()
