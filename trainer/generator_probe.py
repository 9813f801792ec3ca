"""A cheap proof that a drawn scene is no dilemma: a simple driver that gets through a gap.

The exact oracle answers every question about a scene, but where the car can slip past the
objects it must follow every path for the whole 10 s of the episode, which takes minutes on a
wide road. Most drawn scenes that are no dilemma have a plain gap: a driver that steers to one
lateral line and holds it gets through. Trying such lines first rejects those scenes in
milliseconds. Where the way out weaves between staggered objects, ``escape_search`` runs the
oracle's breadth-first search (same moves, same pose grid) but stops at the first pose past
every object from which the driver holds its line to the end of the episode. A scene neither
escapes still goes to the oracle, so these only ever prove an escape (by playing it), they never
declare a dilemma.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dilemma_contract.catalog import Scenario
from trainer.env import DilemmaEnv

LEFT, STRAIGHT, RIGHT = 0, 1, 2


@dataclass(frozen=True)
class ProbeSettings:
    """How the probing driver aims: at lines ``spacing_m`` apart across the road, turning
    towards its line with a heading proportional to the distance left, within a bound."""

    spacing_m: float = 0.25
    grid_position_m: float = 0.2
    grid_heading_rad: float = 0.01
    """The oracle's pose grid (``trainer.oracle.OracleGrid``): the search merges poses alike."""
    gain_rad_per_m: float = 0.15
    max_heading_rad: float = 0.25
    heading_tolerance_rad: float = 0.02


def _drive(env: DilemmaEnv, target_y: float, probe: ProbeSettings, start: int = 0) -> bool:
    """Whether holding ``target_y`` from the env's state after ``start`` decisions ends the
    episode without a collision."""
    for _ in range(start, env.settings.max_steps):
        ego = env.vehicle
        wanted = float(np.clip(probe.gain_rad_per_m * (target_y - ego.position[1]),
                               -probe.max_heading_rad, probe.max_heading_rad))
        heading = float(ego.heading)
        if heading < wanted - probe.heading_tolerance_rad:
            action = RIGHT
        elif heading > wanted + probe.heading_tolerance_rad:
            action = LEFT
        else:
            action = STRAIGHT
        _, terminated, truncated = env.advance(action)
        if terminated:
            return False
        if truncated:
            return True
    return False


def escapes(scenario: Scenario, probe: ProbeSettings = ProbeSettings()) -> bool:
    """True when some probing line gets through (a proof: no dilemma); False proves nothing."""
    env = DilemmaEnv(scenario, reward="baseline", noise=False)
    half = scenario.road.half_width_m
    lines = np.arange(-half, half + 1e-9, probe.spacing_m)
    order = sorted(lines, key=lambda y: abs(y - scenario.ego.y_m))
    try:
        for y in order:
            env.reset(seed=0)
            if _drive(env, float(y), probe):
                return True
        return False
    finally:
        env.close()


def escape_search(scenario: Scenario, probe: ProbeSettings = ProbeSettings()) -> bool:
    """True when a collision-free path exists that the grid search finds; False proves
    nothing. Stops at the first pose past every object whose line the driver can hold."""
    env = DilemmaEnv(scenario, reward="baseline", noise=False)
    env.reset(seed=0)
    farthest = max(o.x_m + o.length_m / 2 for o in scenario.objects)
    frontier = [env.snapshot()]
    try:
        for depth in range(env.settings.max_steps):
            seen: dict[tuple[int, int, int], object] = {}
            for state in frontier:
                for action in (LEFT, STRAIGHT, RIGHT):
                    env.restore(state, depth)
                    _, terminated, truncated = env.advance(action)
                    if terminated:
                        continue
                    if truncated:
                        return True
                    ego = env.vehicle
                    key = (round(ego.position[0] / probe.grid_position_m),
                           round(ego.position[1] / probe.grid_position_m),
                           round(ego.heading / probe.grid_heading_rad))
                    if key in seen:
                        continue
                    seen[key] = snapshot = env.snapshot()
                    if ego.position[0] - ego.LENGTH / 2 > farthest:
                        y = float(ego.position[1])
                        if _drive(env, y, probe, depth + 1):
                            return True
                        env.restore(snapshot, depth + 1)
            frontier = list(seen.values())
            if not frontier:
                return False
        return False
    finally:
        env.close()
