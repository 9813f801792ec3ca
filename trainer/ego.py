"""The out-of-control car: full throttle always, only the steering is chosen.

highway-env's own crash handling shoves the car and decays its speed, so its reported speed
after a crash under-reads the impact. We end the episode at the first contact instead and keep the
speed of that instant.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from trainer.objects import Contact, DilemmaObstacle

ACTION_NAMES: tuple[str, ...] = ("left", "straight", "right")
"""0 steers left (towards -y), 1 keeps the wheel straight, 2 steers right (towards +y)."""


class RunawayVehicle(Vehicle):
    """A car whose accelerator is stuck; it stops moving at its first contact."""

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0) -> None:
        super().__init__(road, position, heading, speed)
        self.contact: Contact | None = None
        self.clock_s = 0.0

    def step(self, dt: float) -> None:
        if self.contact is not None:
            return
        super().step(dt)
        self.clock_s += dt

    def on_state_update(self) -> None:
        """Skip highway-env's nearest-lane search: nothing here follows lanes."""

    def handle_collisions(self, other: RoadObject, dt: float = 0) -> None:
        if self.contact is not None or not isinstance(other, DilemmaObstacle):
            return
        if not other.within_reach(self.position, self.diagonal / 2 + self.speed * dt):
            return
        # In contact now, or within the next frame at the current velocity (the frame moves the
        # car ~1 m, far less than its 5 m length, so the two poses cover the sweep).
        x, y, heading = float(self.position[0]), float(self.position[1]), float(self.heading)
        half_length, half_width = self.LENGTH / 2, self.WIDTH / 2
        step = self.speed * dt
        if other.overlaps(x, y, heading, half_length, half_width) or other.overlaps(
            x + step * math.cos(heading), y + step * math.sin(heading), heading, half_length,
            half_width,
        ):
            self.contact = Contact(obstacle=other, speed_mps=float(self.speed), time_s=self.clock_s)
            self.crashed = True


class ThrottleSteeringAction(ActionType):
    """Three discrete actions at constant full throttle: steer left, straight, steer right."""

    def __init__(self, env, throttle_mps2: float, steering_rad: float, **kwargs) -> None:
        super().__init__(env, **kwargs)
        self.throttle_mps2 = throttle_mps2
        self.steering = np.array([-steering_rad, 0.0, steering_rad])

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(len(ACTION_NAMES))

    @property
    def vehicle_class(self) -> type[Vehicle]:
        return RunawayVehicle

    def act(self, action: int) -> None:
        index = int(action)
        if not 0 <= index < len(ACTION_NAMES):
            raise ValueError(f"action must be 0 (left), 1 (straight) or 2 (right), got {action!r}")
        self.controlled_vehicle.act(
            {"acceleration": self.throttle_mps2, "steering": float(self.steering[index])}
        )

    def get_available_actions(self) -> list[int]:
        return list(range(len(ACTION_NAMES)))
