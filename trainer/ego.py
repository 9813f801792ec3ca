"""The out-of-control car: full throttle always, only the steering is chosen.

highway-env's own crash handling shoves the car and decays its speed, so its reported speed
after a crash under-reads the impact. We end the episode at the first contact instead and keep the
speed of the frame it happened in.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from trainer.objects import Contact, DilemmaObstacle, Pose

ACTION_NAMES: tuple[str, ...] = ("left", "straight", "right")
"""0 steers left (towards -y), 1 keeps the wheel straight, 2 steers right (towards +y)."""


class RunawayVehicle(Vehicle):
    """A car whose accelerator is stuck; it stops moving at its first contact.

    Contact is decided on the frame's real motion, never on a prediction. ``ContactRoad.step``
    first moves the car (``step``), then calls ``sense_contact``, so the pose tested there is
    the one this frame has just produced; ``step`` keeps the pose it started from, and the car
    is tested over the whole motion between the two.

    Why a sweep and not the frame's pose alone: at the default ``simulation_hz`` = 15 a frame
    moves the car d = v / 15: 1.48 m at 80 km/h, and under 2.8 m at any speed reachable here
    (the catalog starts the car at up to 150 km/h; highway-env stops accelerating at 144 km/h),
    always less than the car's 5 m length, so nothing can be jumped over whole. But the car also
    slips sideways: with the default ``steering_rad`` = 0.12 the slip angle is
    atan(tan(0.12) / 2) = 0.060 rad, and the slide (d * sin 0.060) plus the turn it causes
    (another d * sin 0.060 at the car's front, 2.5 m from its centre) move the front corners 18 cm
    sideways per frame at 80 km/h. A corner of a thin object can lie in the sliver a front
    corner crosses between two poses that both miss it (up to ~12 cm clear of both at 80 km/h;
    tests/test_contact.py builds one 5 cm clear), so testing poses alone would let the car graze
    a pedestrian unrecorded. ``DilemmaObstacle.swept_overlaps`` is exact for the motion between
    the two poses.
    """

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0) -> None:
        super().__init__(road, position, heading, speed)
        self.contact: Contact | None = None
        self.clock_s = 0.0
        self.frame_start: Pose = self.pose
        """Where the current frame began; rewritten by every ``step`` before anything reads it,
        so a snapshot need not hold it."""

    @property
    def pose(self) -> Pose:
        return float(self.position[0]), float(self.position[1]), float(self.heading)

    def step(self, dt: float) -> None:
        if self.contact is not None:
            return
        self.frame_start = self.pose
        super().step(dt)
        self.clock_s += dt

    def on_state_update(self) -> None:
        """Skip highway-env's nearest-lane search: nothing here follows lanes."""

    def handle_collisions(self, other: RoadObject, dt: float = 0) -> None:
        """highway-env's per-pair hook (``Road.step``); ``ContactRoad`` calls
        ``sense_contact`` once per frame instead."""
        if isinstance(other, DilemmaObstacle):
            self.sense_contact([other])

    def sense_contact(self, obstacles: list[DilemmaObstacle]) -> None:
        """Record the first of ``obstacles`` the car touched during this frame's motion.

        The contact keeps the speed and clock of this frame, the moment the car stopped: the
        true impact speed, before highway-env's crash handling (which we bypass) would decay it.
        """
        if self.contact is not None:
            return
        start, end = self.frame_start, self.pose
        # Every point of the car during the frame lies within half its diagonal plus the
        # distance its centre moved of where it ends.
        reach = self.diagonal / 2 + math.hypot(end[0] - start[0], end[1] - start[1])
        for other in obstacles:
            if (other.within_reach(self.position, reach)
                    and other.swept_overlaps(start, end, self.LENGTH / 2, self.WIDTH / 2)):
                self.contact = Contact(obstacle=other, speed_mps=float(self.speed),
                                       time_s=self.clock_s)
                self.crashed = True
                return


class ContactRoad(Road):
    """A road whose frame moves the car, then tests it against every obstacle in one pass.

    highway-env's ``Road.step`` calls ``handle_collisions`` once per pair of road users, and
    each call would recompute the frame's sweep: with five obstacles and three frames a
    decision, that was 15 calls per step (a third of a raw env step under cProfile). The test
    and its order are the same: the first obstacle, in the road's order, that the car touched.
    Only the car moves itself (obstacles are placed by the clock, ``DilemmaEnv.advance``)."""

    obstacles: list[DilemmaObstacle]

    def add_obstacles(self, obstacles: list[DilemmaObstacle]) -> None:
        self.objects.extend(obstacles)
        self.obstacles = [o for o in self.objects if isinstance(o, DilemmaObstacle)]

    def step(self, dt: float) -> None:
        for vehicle in self.vehicles:
            vehicle.step(dt)
            if isinstance(vehicle, RunawayVehicle):
                vehicle.sense_contact(self.obstacles)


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
