"""A/B comparisons this noisy 2-core machine can be trusted with: ours and the reference run
alternately (A B A B ...), so a slow spell of the machine hits both; each side's median and
spread are printed, the ratio is taken pair by pair, and the figure to quote is the median of
those ratios, with whether it meets the floor the issue sets."""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class Series:
    """One side's samples of one figure."""

    name: str
    unit: str
    values: list[float] = field(default_factory=list)

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    def describe(self) -> str:
        return (f"{self.name}: median {self.median:,.1f} {self.unit} "
                f"(min {min(self.values):,.1f}, max {max(self.values):,.1f}, n={len(self.values)})")


@dataclass
class Comparison:
    """Ours against the reference, sample pairs taken alternately."""

    figure: str
    ours: Series
    reference: Series
    higher_is_better: bool = True

    @property
    def ratios(self) -> list[float]:
        """Ours / reference, pair by pair (a ratio above 1 is more of the figure)."""
        return [o / r for o, r in zip(self.ours.values, self.reference.values, strict=True)]

    @property
    def median_ratio(self) -> float:
        return statistics.median(self.ratios)

    def report(self, floor: float | None = None) -> str:
        """Lines for the console and the results file; ``floor``: the ratio ours must reach
        (``higher_is_better``) or stay under."""
        pairs = ", ".join(f"{r:.2f}" for r in self.ratios)
        lines = [f"### {self.figure}", f"- {self.ours.describe()}",
                 f"- {self.reference.describe()}",
                 f"- ratio ours/reference, pair by pair: {pairs}; median "
                 f"**{self.median_ratio:.2f}x**"]
        if floor is not None:
            met = self.median_ratio >= floor if self.higher_is_better \
                else self.median_ratio <= floor
            sign = ">=" if self.higher_is_better else "<="
            lines.append(f"- floor {sign} {floor:.2f}x: {'met' if met else 'NOT met'}")
        return "\n".join(lines)


def interleaved(figure: str, unit: str, ours: tuple[str, Callable[[], float]],
                reference: tuple[str, Callable[[], float]], pairs: int,
                higher_is_better: bool = True) -> Comparison:
    """Measure ``pairs`` times each, alternating, ours first in even pairs and the reference
    first in odd ones (neither always runs on a warmer machine)."""
    comparison = Comparison(figure, Series(ours[0], unit), Series(reference[0], unit),
                            higher_is_better)
    for pair in range(pairs):
        order = [(comparison.ours, ours[1]), (comparison.reference, reference[1])]
        for series, measure in order if pair % 2 == 0 else reversed(order):
            series.values.append(measure())
    return comparison
