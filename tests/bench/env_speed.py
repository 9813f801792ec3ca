"""Env steps/s of ``dilemma-v0`` with both observations, against highway-env's stock pandas
Kinematics observation on the same scene, measured in one run (this machine is noisy).

    .venv/bin/python tests/bench/env_speed.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
from highway_env.envs.common.observation import observation_factory

from trainer.env import DilemmaEnv


class StockKinematicsEnv(DilemmaEnv):
    """Our scene observed through highway-env's own (pandas) Kinematics observation."""

    def define_spaces(self) -> None:
        super().define_spaces()
        self.observation_type = observation_factory(
            self, {"type": "Kinematics", "vehicles_count": 9, "include_obstacles": True,
                   "see_behind": True, "absolute": False}
        )
        self.observation_space = self.observation_type.space()


def steps_per_second(env: DilemmaEnv, steps: int) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    started = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    ours = steps_per_second(DilemmaEnv("junction", obs="kinematics"), args.steps)
    rgb = steps_per_second(DilemmaEnv("junction", obs="rgb"), args.steps // 3)
    stock = steps_per_second(StockKinematicsEnv("junction", obs="kinematics"), args.steps // 3)
    print(f"kinematics (numpy, ours):        {ours:8.0f} steps/s")
    print(f"rgb {DilemmaEnv('junction').settings.image_width}x"
          f"{DilemmaEnv('junction').settings.image_height} (ours):              {rgb:8.0f} steps/s")
    print(f"stock highway-env Kinematics:    {stock:8.0f} steps/s")
    print(f"ratio kinematics / stock:        {ours / stock:8.2f}x")
    print(f"floor 500 steps/s (kinematics):  {'met' if ours >= 500 else 'NOT met'}")


if __name__ == "__main__":
    main()
