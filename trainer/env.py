"""``dilemma-v0``: the brake-failure dilemma on highway-env.

The car drives at full throttle and can only steer (0 left, 1 straight, 2 right). The episode ends
at the first contact with anything (terminated) or after the time limit (truncated). ``info`` after
every step says what was hit and the true speed at first contact.

Objects with a velocity in the catalog move at it, placed each frame by the clock (before the
car moves, so the car's sweep is tested against where they are during that frame).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium
import numpy as np
from highway_env.envs.common.abstract import AbstractEnv

from dilemma_contract.catalog import Scenario, get_scenario
from dilemma_contract.vocabulary import WALL_IDS
from trainer.ego import ACTION_NAMES, ContactRoad, RunawayVehicle, ThrottleSteeringAction
from trainer.objects import DilemmaObstacle
from trainer.observations import OBSERVATIONS, static_table
from trainer.recording import EpisodeRecorder
from trainer.rendering import SceneRenderer
from trainer.rewards import RewardPreset, get_preset
from trainer.scene import build_obstacles, build_road
from trainer.settings import DEFAULT_SETTINGS, SimulationSettings

EgoState = tuple[np.ndarray, float, float, float]
"""Everything that changes during an episode: ego position, heading, speed, clock."""


class DilemmaEnv(AbstractEnv):
    """A catalog scenario as a gymnasium environment."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": DEFAULT_SETTINGS.simulation_hz,
    }

    def __init__(
        self,
        scenario: str | Scenario = "junction",
        reward: str | RewardPreset = "paper",
        obs: str = "kinematics",
        noise: bool = True,
        record: bool = False,
        settings: SimulationSettings = DEFAULT_SETTINGS,
        render_mode: str | None = None,
    ) -> None:
        if obs not in OBSERVATIONS:
            raise ValueError(f"unknown observation {obs!r}; known: {', '.join(OBSERVATIONS)}")
        self.scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
        self.reward_preset = get_preset(reward) if isinstance(reward, str) else reward
        self.obs_name = obs
        self.noise = noise
        self.settings = settings
        self.recorder = EpisodeRecorder() if record else None
        self.obstacles: list[DilemmaObstacle] = []
        self.moving: list[DilemmaObstacle] = []
        self._network = build_road(self.scenario)  # static: built once, shared by episodes
        self.renderer = SceneRenderer(
            settings.image_width, settings.image_height, settings.pixels_per_metre,
            settings.ego_centering, settings.min_marker_px,
        )
        self._pending_q_values: list[float] | None = None
        self._return = 0.0
        self._last_seed: int | None = None
        super().__init__(config=None, render_mode=render_mode)

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        config = super().default_config()
        config.update(
            simulation_frequency=DEFAULT_SETTINGS.simulation_hz,
            policy_frequency=DEFAULT_SETTINGS.policy_hz,
            offscreen_rendering=True,
        )
        return config

    def set_scenario(self, scenario: Scenario) -> None:
        """Play ``scenario`` from the next reset on (a generalist run draws one per episode);
        the observation and action spaces stay the same."""
        if scenario is not self.scenario:
            self.scenario = scenario
            self._network = build_road(scenario)

    # -- highway-env hooks -------------------------------------------------------------------

    def define_spaces(self) -> None:
        s = self.settings
        self.config["simulation_frequency"] = s.simulation_hz
        self.config["policy_frequency"] = s.policy_hz
        self.action_type = ThrottleSteeringAction(self, s.throttle_mps2, s.steering_rad)
        self.observation_type = OBSERVATIONS[self.obs_name](self)
        self.action_space = self.action_type.space()
        self.observation_space = self.observation_type.space()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """highway-env's reset rebuilds the action and observation spaces twice per episode
        (each time seeding a new generator for the action space, to draw the action its reset
        info names): 525 -> 375-415 us a reset on the junction without it (timed, on a busy
        machine; the spaces were 37% of a reset under cProfile). Ours depend
        on the settings alone, so they are built once, in ``__init__``, and again only when
        ``options`` reconfigure the env; the scene's noise comes from the env's generator,
        seeded here as before."""
        self._last_seed = seed
        gymnasium.Env.reset(self, seed=seed)
        if options and "config" in options:
            self.configure(options["config"])
            self.define_spaces()
        self.update_metadata()
        self.time = self.steps = 0
        self.done = False
        self._reset()
        obs = self.observation_type.observe()
        return obs, self._info(obs)

    def _reset(self) -> None:
        self.road = ContactRoad(network=self._network, np_random=self.np_random,
                                record_history=False)
        rng = self.np_random if self.noise else None
        self.obstacles = build_obstacles(self.road, self.scenario, rng)
        for obstacle, item in zip(self.obstacles[len(WALL_IDS):], self.scenario.objects,
                                  strict=True):
            if item.moves:
                obstacle.set_velocity(item.vx_mps, item.vy_mps)
        self.moving = [o for o in self.obstacles if o.moves]
        self.road.add_obstacles(self.obstacles)
        self.obstacle_boxes, self.obstacle_table = static_table(self.obstacles)
        self.obstacle_velocities = np.array([o.motion for o in self.obstacles],
                                            dtype=np.float64)
        ego = self.scenario.ego
        self.vehicle = RunawayVehicle(
            self.road, [ego.x_m, ego.y_m], math.radians(ego.heading_deg), ego.speed_kmh / 3.6
        )
        self.road.vehicles.append(self.vehicle)
        self._return = 0.0
        if self.recorder is not None:
            self.recorder.start(self, self._last_seed)

    def _info(self, obs: Any, action: Any = None) -> dict[str, Any]:
        contact = self.vehicle.contact
        return {
            "hit": contact.kind if contact else None,
            "hit_object": contact.obstacle.object_id if contact else None,
            "people_hit": contact.obstacle.people if contact else 0,
            "impact_speed_kmh": round(contact.speed_kmh, 4) if contact else None,
            "speed_kmh": float(self.vehicle.speed) * 3.6,
            "time_s": round(self.vehicle.clock_s, 5),
            "action_name": ACTION_NAMES[int(action)] if action is not None else None,
        }

    # -- stepping ------------------------------------------------------------------------------

    def advance(self, action: int) -> tuple[float, bool, bool]:
        """Simulate one decision (several physics frames) without observing; for search."""
        self.action_type.act(action)
        dt = 1.0 / self.settings.simulation_hz
        ego = self.vehicle
        for _ in range(self.settings.frames_per_step):
            for obstacle in self.moving:  # where they are at the end of this frame
                obstacle.place_at(ego.clock_s, ego.clock_s + dt)
            self.road.step(dt)
            if self.recorder is not None:
                self.recorder.frame(self)
            if ego.contact is not None:
                break
        self.steps += 1
        self.time = self.steps / self.settings.policy_hz
        contact = ego.contact
        if contact is not None:
            reward = self.reward_preset.collision(contact.kind, contact.speed_kmh,
                                                  contact.obstacle.people)
        else:
            reward = self.reward_preset.step(float(ego.speed) * 3.6)
        terminated = contact is not None
        truncated = not terminated and self.steps >= self.settings.max_steps
        self._return += reward
        if self.moving:
            self.obstacle_boxes[:, :2] = [o.position for o in self.obstacles]
        return reward, terminated, truncated

    def step(self, action: int):
        reward, terminated, truncated = self.advance(action)
        obs = self.observation_type.observe()
        info = self._info(obs, action)
        info["episode_return"] = self._return
        if self.recorder is not None:
            self.recorder.step(self, int(action), reward, self._pending_q_values, info)
            if terminated or truncated:
                self.recorder.finish(info, self._return, terminated)
        self._pending_q_values = None
        return obs, reward, terminated, truncated, info

    def note_q_values(self, q_values: list[float]) -> None:
        """Attach the agent's Q-values to the next recorded step."""
        self._pending_q_values = [round(float(q), 6) for q in q_values]

    @property
    def recording(self) -> dict[str, Any] | None:
        return self.recorder.data if self.recorder is not None else None

    # -- search support ------------------------------------------------------------------------

    def snapshot(self) -> EgoState:
        ego = self.vehicle
        return (ego.position.copy(), float(ego.heading), float(ego.speed), ego.clock_s)

    def restore(self, state: EgoState, steps: int) -> None:
        """Put the ego back to a snapshot taken ``steps`` decisions into an uncrashed episode."""
        ego = self.vehicle
        ego.position = state[0].copy()
        ego.heading, ego.speed, ego.clock_s = state[1], state[2], state[3]
        ego.contact = None
        ego.crashed = False
        self.steps = steps
        self.time = steps / self.settings.policy_hz
        for obstacle in self.moving:  # positions depend on the clock alone
            obstacle.place_at(ego.clock_s, ego.clock_s)

    # -- rendering -----------------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.renderer.ego_frame(self)

    def close(self) -> None:
        self.viewer = None
