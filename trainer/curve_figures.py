"""Reward curves drawn alike by ``trainer sweep`` and ``trainer study``: a mean line over seeds
in its algorithm's colour, with a translucent band of one standard deviation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dilemma_contract.vocabulary import PALETTE, RGB

BAND_OPACITY = 0.2


def algorithm_colour(algo: str) -> RGB:
    return PALETTE.get(algo, PALETTE["other"])


def mean_std_traces(steps: Sequence[float], mean: Sequence[float], std: Sequence[float],
                    algo: str, name: str, **line: Any) -> list[Any]:
    """The band, then the mean line (``line``: further plotly options of the line, e.g. its
    legend group)."""
    import plotly.graph_objects as go

    r, g, b = algorithm_colour(algo)
    x, mean_, std_ = np.asarray(steps), np.asarray(mean), np.asarray(std)
    band = go.Scatter(x=np.concatenate([x, x[::-1]]),
                      y=np.concatenate([mean_ + std_, (mean_ - std_)[::-1]]), fill="toself",
                      fillcolor=f"rgba({r},{g},{b},{BAND_OPACITY})", line={"width": 0},
                      hoverinfo="skip", showlegend=False, legendgroup=line.get("legendgroup"))
    return [band, go.Scatter(x=x, y=mean_, name=name, line={"color": f"rgb({r},{g},{b})"},
                             **line)]
