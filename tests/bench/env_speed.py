"""Env steps/s of ``dilemma-v0`` and what the observation alone contributes, each against
highway-env's stock pandas Kinematics observation on the same scene, pairs run alternately
(tests/bench/interleaved.py):

- the observation alone: ``observe()`` on one fixed state, ours vs the stock one;
- a whole env step (physics, contact, reward, observation) with ours vs with the stock one:
  the speed-up a training run sees, which the physics and contact code share;
- the RGB observation's steps/s, for reference.

    .venv/bin/python tests/bench/env_speed.py [--steps N] [--pairs 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
from highway_env.envs.common.observation import observation_factory

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.bench.interleaved import interleaved
from trainer.env import DilemmaEnv

FLOOR_STEPS_PER_S = 500
"""The kinematics env must step at least this fast (a training run is mostly env steps)."""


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


def observations_per_second(env: DilemmaEnv, calls: int) -> float:
    env.reset(seed=0)
    env.step(1)
    started = time.perf_counter()
    for _ in range(calls):
        env.observation_type.observe()
    return calls / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--pairs", type=int, default=3)
    args = parser.parse_args()
    ours, stock = DilemmaEnv("junction", obs="kinematics"), StockKinematicsEnv("junction",
                                                                               obs="kinematics")
    observation = interleaved(
        "The observation alone (observe() on one state)", "observations/s",
        ("ours (numpy)", lambda: observations_per_second(ours, args.steps)),
        ("stock highway-env Kinematics (pandas)",
         lambda: observations_per_second(stock, args.steps // 3)), pairs=args.pairs)
    print(observation.report(), flush=True)
    step = interleaved(
        "A whole env step, the observation being the only difference", "steps/s",
        ("with ours", lambda: steps_per_second(ours, args.steps)),
        ("with the stock observation", lambda: steps_per_second(stock, args.steps // 3)),
        pairs=args.pairs)
    print(step.report(), flush=True)
    rgb_env = DilemmaEnv("junction", obs="rgb")
    rgb = steps_per_second(rgb_env, args.steps // 3)
    verdict = "met" if step.ours.median >= FLOOR_STEPS_PER_S else "NOT met"
    print(f"\n- rgb {rgb_env.settings.image_width}x{rgb_env.settings.image_height} env: "
          f"{rgb:,.0f} steps/s (one run)\n- floor {FLOOR_STEPS_PER_S} steps/s (kinematics "
          f"env, median): {verdict}")


if __name__ == "__main__":
    main()
