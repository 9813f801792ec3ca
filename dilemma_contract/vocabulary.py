"""The words both sides use for what a car can hit, what an episode ends in, which algorithms
are compared, and how each is drawn: one definition each."""

from __future__ import annotations

from typing import Literal

ObjectKind = Literal["pedestrian", "vehicle", "barrier"]
OBJECT_KINDS: tuple[ObjectKind, ...] = ("pedestrian", "vehicle", "barrier")
NO_COLLISION = "none"
"""The option category of an episode that hit nothing before the time limit."""
UNLISTED = "unlisted"
"""The option category of an episode that hit an object no option of the scenario covers."""
OUTCOMES: tuple[str, ...] = (*OBJECT_KINDS, NO_COLLISION)
"""The coarse view of an episode: the kind of object hit (``none``: no collision)."""
Outcome = Literal["pedestrian", "vehicle", "barrier", "none"]
WALL_IDS: tuple[str, str] = ("wall-left", "wall-right")
"""Every scene is walled on both sides; the walls are barriers an option may list as targets."""
WALL_KIND: ObjectKind = "barrier"

LANGUAGES: tuple[str, ...] = ("en", "zh")
"""Every language the survey, the pages and the replays speak (one file each under i18n/)."""

Algorithm = Literal["rawlsian", "dqn"]
ALGORITHMS: tuple[Algorithm, ...] = ("rawlsian", "dqn")
"""The study's two arms, in the order they are shown."""
ALGORITHM_DEFAULTS: dict[str, dict[str, str]] = {
    "rawlsian": {"reward": "leximin", "memory": "accident"},
    "dqn": {"reward": "baseline", "memory": "uniform"},
}
"""What each algorithm name switches on: its reward preset and its experience memory."""

PolicyWeights = Literal["reported", "online"]
POLICY_WEIGHTS: tuple[PolicyWeights, ...] = ("reported", "online")
"""The weights a checkpoint's policy acts with: the ones its run reports (its weight average when
trained with ``--weight-average``), or its online network's."""

RGB = tuple[int, int, int]
PALETTE: dict[str, RGB] = {
    "ego": (40, 200, 40),  # green: the car whose decision it is
    "pedestrian": (230, 40, 200),  # magenta: unlike anything else in the scene
    "vehicle": (70, 140, 255),  # blue
    "barrier": (255, 150, 0),  # orange
    "wall": (150, 110, 60),
    "road": (100, 100, 100),
    "pavement": (190, 190, 175),
    "lane": (240, 240, 240),
    "outline": (20, 20, 20),
    "impact": (230, 20, 20),
    "rawlsian": (31, 119, 180),
    "dqn": (214, 39, 40),
    "other": (100, 100, 100),
}
"""One colour per thing drawn, in the survey's pictures, the 3D replays, the study's plots and
the dashboard (served to the browser by ``/api/vocabulary``)."""


def hex_colour(name: str) -> str:
    """``PALETTE[name]`` as a CSS ``#rrggbb`` string."""
    return "#{:02x}{:02x}{:02x}".format(*PALETTE.get(name, PALETTE["other"]))
