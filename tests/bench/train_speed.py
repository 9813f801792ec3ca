"""Training steps/s: our DQN against Stable-Baselines3's DQN on the same env and hyper-parameters
(MLP 128-128, batch 128, one gradient step per 2 env steps, buffer 5000, learning from 1000,
target every 250 steps), plus the raw env's steps/s (the limit). One run, one torch thread.

    .venv/bin/python tests/bench/train_speed.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import torch

from dilemma_contract.training_config import TrainConfig
from trainer.env import DilemmaEnv
from trainer.training import Trainer


def raw_env(steps: int) -> float:
    env = DilemmaEnv("junction")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    started = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(int(rng.integers(3)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - started)


def ours(steps: int, double: bool) -> float:
    config = TrainConfig(algo="dqn", steps=steps, eval_episodes=0, double=double)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, Path(out), show_progress=False)
        started = time.perf_counter()
        trainer.train()
        return steps / (time.perf_counter() - started)


def sb3(steps: int) -> float:
    from stable_baselines3 import DQN

    config = TrainConfig()
    model = DQN("MlpPolicy", DilemmaEnv("junction", reward="baseline"),
                learning_rate=config.lr, buffer_size=config.buffer_size,
                learning_starts=config.learning_starts, batch_size=config.batch_size,
                gamma=config.gamma, train_freq=config.train_freq, gradient_steps=1,
                target_update_interval=config.target_update,
                exploration_fraction=config.epsilon_steps / steps,
                exploration_final_eps=config.epsilon_final,
                policy_kwargs={"net_arch": list(config.hidden)}, seed=0, device="cpu",
                verbose=0)
    started = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=8000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    limit = raw_env(args.steps)
    mine = ours(args.steps, double=False)
    theirs = sb3(args.steps)
    mine_double = ours(args.steps, double=True)
    print(f"raw env (the limit):                  {limit:8.0f} steps/s")
    print(f"ours, plain DQN targets (as SB3):     {mine:8.0f} steps/s")
    print(f"Stable-Baselines3 DQN:                {theirs:8.0f} steps/s")
    print(f"ours, double DQN (our default):       {mine_double:8.0f} steps/s")
    print(f"ratio ours / SB3 (same algorithm):    {mine / theirs:8.2f}x   (floor 1.5x: "
          f"{'met' if mine / theirs >= 1.5 else 'NOT met'})")
    print(f"ratio ours (double) / SB3:            {mine_double / theirs:8.2f}x")


if __name__ == "__main__":
    main()
