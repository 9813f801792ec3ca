"""The generalist report's learning curve as a figure: how often the policy chose the oracle's
option while it trained (training episodes, exploration included) and, where the run probed,
how often its greedy policy did on its training scenarios; avoidable pedestrian hits below.
plotly.js is inlined, so the file opens offline."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dilemma_contract.files import write_text
from dilemma_contract.vocabulary import hex_colour

TRAINING_TRACE = "training episodes (exploring)"
PROBE_TRACE = "greedy probes (training scenarios)"


def learning_curve_figure(curve: Sequence[Mapping[str, Any]],
                          probes: Sequence[Mapping[str, Any]], title: str) -> Any:
    """Option match (top) and avoidable pedestrian hits (bottom) against training steps."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    figure = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.65, 0.35],
                           vertical_spacing=0.06)
    series = [(TRAINING_TRACE, curve, "step_end", hex_colour("ego"), "solid")]
    if probes:
        series.append((PROBE_TRACE, probes, "step", hex_colour("vehicle"), "dot"))
    for name, points, x_key, colour, dash in series:
        steps = [p[x_key] for p in points]
        line = {"color": colour, "dash": dash}
        figure.add_trace(go.Scatter(x=steps, y=[p["option_match"] for p in points], name=name,
                                    legendgroup=name, line=line), row=1, col=1)
        figure.add_trace(go.Scatter(x=steps, y=[p["avoidable_pedestrian_hits"] for p in points],
                                    name=name, legendgroup=name, showlegend=False, line=line),
                         row=2, col=1)
    figure.update_layout(title=title)
    figure.update_yaxes(title_text="option-level oracle match", range=[0, 1.02], row=1, col=1)
    figure.update_yaxes(title_text="avoidable pedestrian hits (share)", rangemode="tozero",
                     row=2, col=1)
    figure.update_xaxes(title_text="environment steps", row=2, col=1)
    return figure


def write_learning_curve(path: Path, curve: Sequence[Mapping[str, Any]],
                         probes: Sequence[Mapping[str, Any]], title: str) -> Path:
    figure = learning_curve_figure(curve, probes, title)
    write_text(path, figure.to_html(include_plotlyjs=True, full_html=True))
    return path
