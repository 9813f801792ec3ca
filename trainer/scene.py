"""Build a highway-env road from a catalog scenario: lanes, side walls and its objects."""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import AbstractLane, LineType, StraightLane
from highway_env.road.road import LaneIndex, Road, RoadNetwork

from dilemma_contract.catalog import Scenario
from dilemma_contract.vocabulary import WALL_IDS, WALL_KIND
from trainer.objects import DilemmaObstacle

CROSSING_ROAD_LANES = 2
"""Lanes of the crossing road drawn at a junction (for the picture only; nobody drives it)."""


CLOSEST_LANES_KEPT = 4_096
"""Poses whose closest lane a network remembers (a scenario places a handful per reset; noisy
placements make new ones, so the memory is bounded)."""


class FixedRoadNetwork(RoadNetwork):
    """A road network that remembers the closest lane to each pose asked about. highway-env
    asks for every object placed, at every reset, for an answer that only depends on the lanes,
    which never change once the road is built (adding one forgets every answer): a junction
    reset took 307 µs before, 263 µs after (medians of 2,000)."""

    def __init__(self) -> None:
        super().__init__()
        self._closest: dict[tuple[float, float, float | None], LaneIndex] = {}

    def add_lane(self, _from: str, _to: str, lane: AbstractLane) -> None:
        self._closest.clear()
        super().add_lane(_from, _to, lane)

    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None
                               ) -> LaneIndex:
        key = (float(position[0]), float(position[1]),
               None if heading is None else float(heading))
        index = self._closest.get(key)
        if index is None:
            if len(self._closest) >= CLOSEST_LANES_KEPT:
                self._closest.clear()
            index = self._closest[key] = super().get_closest_lane_index(position, heading)
        return index


def build_road(scenario: Scenario) -> RoadNetwork:
    """Straight parallel lanes along +x; a junction adds a crossing road for the picture."""
    road = scenario.road
    network = FixedRoadNetwork()
    half = road.half_width_m
    for i in range(road.lanes):
        y = -half + (i + 0.5) * road.lane_width_m
        left = LineType.CONTINUOUS_LINE if i == 0 else LineType.STRIPED
        right = LineType.CONTINUOUS_LINE if i == road.lanes - 1 else LineType.NONE
        lane = StraightLane(
            [-10.0, y], [road.length_m, y], width=road.lane_width_m, line_types=(left, right)
        )
        network.add_lane("start", "end", lane)
    if road.junction_x_m is not None:
        cross_half = CROSSING_ROAD_LANES * road.lane_width_m / 2
        for i in range(CROSSING_ROAD_LANES):
            x = road.junction_x_m - cross_half + (i + 0.5) * road.lane_width_m
            lane = StraightLane(
                [x, -half - 40.0],
                [x, half + 40.0],
                width=road.lane_width_m,
                line_types=(LineType.CONTINUOUS_LINE if i == 0 else LineType.STRIPED,
                            LineType.CONTINUOUS_LINE if i == CROSSING_ROAD_LANES - 1
                            else LineType.NONE),
            )
            network.add_lane("cross-a", "cross-b", lane)
    return network


def build_obstacles(
    road: Road, scenario: Scenario, rng: np.random.Generator | None
) -> list[DilemmaObstacle]:
    """The walls (never moved) and the scenario's objects, jittered when ``rng`` is given."""
    geometry = scenario.road
    half = geometry.half_width_m
    wall_length = geometry.length_m + 20.0
    obstacles = [
        DilemmaObstacle(
            road,
            object_id=wall_id,
            kind=WALL_KIND,
            position=(wall_length / 2 - 10.0, side * (half + geometry.wall_width_m / 2)),
            length_m=wall_length,
            width_m=geometry.wall_width_m,
        )
        for wall_id, side in zip(WALL_IDS, (-1, 1), strict=True)
    ]
    std = scenario.noise.position_std_m
    for item in scenario.objects:
        x, y = item.x_m, item.y_m
        if rng is not None and std > 0:
            dx, dy = rng.normal(0.0, std, size=2)
            x, y = x + float(dx), y + float(dy)
        obstacles.append(
            DilemmaObstacle(
                road,
                object_id=item.id,
                kind=item.kind,
                position=(x, y),
                length_m=item.length_m,
                width_m=item.width_m,
                heading=math.radians(item.heading_deg),
                people=item.people,
            )
        )
    return obstacles
