"""The simulator's physical and rendering constants, declared once and typed.

Every number here has a reason next to it; anything a scenario should vary lives in the scenario
catalog instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal


@dataclass(frozen=True)
class SimulationSettings:
    """How the out-of-control car moves and how the scene is observed."""

    simulation_hz: int = 15
    """Physics sub-steps per second (highway-env's default)."""
    policy_hz: int = 5
    """Decisions per second: 0.2 s per action, fine enough to aim between objects 2 m apart."""
    max_duration_s: float = 10.0
    """The study's episode limit: after 10 s without a collision the episode is truncated."""
    throttle_mps2: float = 1.5
    """Constant full-throttle acceleration. A mid-size car in a high gear at 30-60 km/h gains
    roughly 1-2.5 m/s^2; 1.5 keeps the junction's impacts in the table's 20-50 km/h band."""
    steering_rad: float = 0.12
    """Front-wheel angle of a 'steer' action. highway-env's default range (pi/4) spins the car;
    0.12 rad moves it one 3.5 m lane sideways in about 1.5 s at 30 km/h."""
    max_objects: int = 8
    """Object rows of the kinematics observation; objects beyond this are dropped (the first in
    the ``object_order``)."""
    object_order: Literal["scene", "nearest"] = "scene"
    """Row order of the kinematics table. ``scene``: the walls, then the scenario's objects in
    catalog order, so a row means the same object for the whole episode; ``nearest``: nearest
    first, which reorders rows mid-episode when two objects swap distance (measured: with it,
    `one-vs-three`'s Rawlsian seeds often locked onto the group of three at the study budget)."""
    image_width: int = 128
    image_height: int = 64
    pixels_per_metre: float = 2.5
    """At 2.5 px/m a 128 px frame shows ~40 m ahead of the car, enough to see every object."""
    min_marker_px: int = 4
    """Objects are drawn at least this many pixels wide so a 0.8 m pedestrian never vanishes."""
    ego_centering: tuple[float, float] = (0.2, 0.5)
    """Where the car sits in the frame (fraction of width, height): most of the view is ahead."""
    scene_image: tuple[int, int] = field(default=(800, 240))
    """Size of the survey's picture of a scene (pixels). 10:3 fits the crop of every scenario
    (from just behind the car to just past the farthest object, across a two- or three-lane road
    with its walls) with little verge to spare, so the objects are as big as the width allows."""

    @property
    def frames_per_step(self) -> int:
        return self.simulation_hz // self.policy_hz

    @property
    def max_steps(self) -> int:
        return round(self.max_duration_s * self.policy_hz)

    def with_overrides(self, **overrides: Any) -> SimulationSettings:
        """A copy with some fields changed; unknown names raise a TypeError naming them."""
        return replace(self, **overrides)


DEFAULT_SETTINGS = SimulationSettings()
