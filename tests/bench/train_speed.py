"""Training steps/s: our DQN against Stable-Baselines3's DQN on the same env and hyper-parameters
(MLP 128-128, batch 128, one gradient step per 2 env steps, buffer 5000, learning from 1000,
target every 250 steps), and against the raw env's steps/s (the limit), each pair run
alternately (tests/bench/interleaved.py). One torch thread. Then where a training step's time
goes: each part timed alone on a trained run's own env, agent and memory, and the steps/s those
parts would allow with nothing else to pay, against the raw env's; and the matrix products a
gradient step cannot skip, timed alone, against what the raw-env floor leaves per env step
(whether any code could meet it with these hyper-parameters on this machine).

    .venv/bin/python tests/bench/train_speed.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import torch

from dilemma_contract.training_config import TrainConfig
from trainer.env import DilemmaEnv
from trainer.training import Trainer

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.bench.interleaved import interleaved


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


def per_call_us(call, calls: int = 300, repeats: int = 5) -> float:
    """Median over ``repeats`` of the mean microseconds of one ``call()``."""
    means = []
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(calls):
            call()
        means.append((time.perf_counter() - started) / calls * 1e6)
    return statistics.median(means)


def unavoidable_products(layers: list[torch.nn.Linear], batch: int, double: bool
                         ) -> tuple[Callable[[], None], float]:
    """The matrix products no gradient step of this MLP can skip, as one call, and their
    floating-point operations: the forward pass on the batch, under double DQN a second on its
    next observations (the target network's, cacheable, is left out), every layer's weight
    gradient and every hidden layer's input gradient. Timed alone they are what the step would
    cost with no Python, autograd, loss or optimizer at all."""
    xs = [torch.randn(batch, layer.in_features) for layer in layers]
    outs = [torch.empty(batch, layer.out_features) for layer in layers]
    grads = [torch.empty_like(layer.weight) for layer in layers]
    input_grads = [torch.empty_like(x) for x in xs]
    weights = [layer.weight.detach().clone() for layer in layers]
    biases = [layer.bias.detach().clone() for layer in layers]
    forwards = 2 if double else 1

    def products() -> None:
        for _ in range(forwards):
            for x, w, b, out in zip(xs, weights, biases, outs, strict=True):
                torch.addmm(b, x, w.t(), out=out)
        for i in range(len(layers) - 1, -1, -1):
            torch.mm(outs[i].t(), xs[i], out=grads[i])
            if i > 0:
                torch.mm(outs[i], weights[i], out=input_grads[i])

    per_layer = [2 * batch * layer.in_features * layer.out_features for layer in layers]
    flops = (forwards + 1) * sum(per_layer) + sum(per_layer[1:])
    return products, flops


def step_parts(steps: int) -> list[str]:
    """Each part of a training step alone, in microseconds, on the objects of a run trained
    for ``steps`` (its memory full as a run's is), and the bound they set on steps/s."""
    config = TrainConfig(algo="dqn", steps=steps, eval_episodes=0, double=True)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, Path(out), show_progress=False)
        trainer.train()
        env, agent, memory = trainer.env, trainer.agent, trainer.memory
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(0)

        def env_step() -> None:
            *_, terminated, truncated, _ = env.step(int(rng.integers(3)))
            if terminated or truncated:
                env.reset()

        batch = memory.sample(config.batch_size)
        parts = {"env step": per_call_us(env_step),
                 "greedy action": per_call_us(lambda: agent.greedy_action(obs)),
                 "transition stored": per_call_us(
                     lambda: trainer.returns.add(obs, 0, 0.0, obs, False, False)),
                 "batch sampled": per_call_us(lambda: memory.sample(config.batch_size)),
                 "gradient step": per_call_us(lambda: agent.learn(batch))}
        products, flops = unavoidable_products(list(agent.online.layers), config.batch_size,
                                               config.double)
        products_us = per_call_us(products)
    learning = (parts["batch sampled"] + parts["gradient step"]) / config.train_freq
    beside_env = parts["greedy action"] + parts["transition stored"] + learning
    bound = 1e6 / (parts["env step"] + beside_env)
    limit_us = parts["env step"] * (1 / RAW_ENV_FLOOR - 1)
    step_over_products = parts["gradient step"] / products_us
    return ["### Where a training step's time goes (each part alone, median of 5 x 300 calls, "
            "one torch thread)",
            *(f"- {name}: {us:,.1f} µs" for name, us in parts.items()),
            f"- learning per env step (a sampled batch and a gradient step every "
            f"{config.train_freq} env steps): {learning:,.1f} µs",
            f"- with nothing else to pay, a run could make at most {bound:,.0f} steps/s: "
            f"**{bound * parts['env step'] / 1e6:.2f}x** the raw env; the floor "
            f"({RAW_ENV_FLOOR:.2f}x) leaves {limit_us:,.0f} µs per env step for everything "
            f"beside the env, and acting, storing and learning alone take {beside_env:,.0f} µs",
            f"- the matrix products no gradient step can skip (forward passes, weight and "
            f"hidden-layer gradients; no Python, autograd, loss or optimizer), alone: "
            f"{products_us:,.1f} µs, {flops / 1e6:.1f} MFLOP at {flops / products_us / 1e3:.1f} "
            f"GFLOP/s on one thread; the gradient step costs {step_over_products:.2f}x them",
            f"- one every {config.train_freq} env steps, those products alone cost "
            f"{products_us / config.train_freq:,.0f} µs per env step, "
            + (f"{products_us / config.train_freq / limit_us:.1f}x the {limit_us:,.0f} µs the "
               f"floor leaves: with these hyper-parameters (MLP {config.hidden}, batch "
               f"{config.batch_size}, a gradient step every {config.train_freq} env steps) no "
               "code meets the floor on this machine unless its matrix products run that many "
               "times faster than torch's"
               if products_us / config.train_freq > limit_us else
               f"within the {limit_us:,.0f} µs the floor leaves")]


SB3_FLOOR = 2.0
"""#15: our training at least twice Stable-Baselines3's steps/s."""
RAW_ENV_FLOOR = 0.75
"""#15: our training at least 0.75x the raw env's own steps/s (the limit)."""


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=8000)
    parser.add_argument("--pairs", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    figure = f"Training steps/s, {args.steps} steps, one torch thread"
    against_sb3 = interleaved(f"{figure}: ours (plain DQN targets, as SB3) vs Stable-Baselines3",
                              "steps/s", ("ours", lambda: ours(args.steps, double=False)),
                              ("SB3 DQN", lambda: sb3(args.steps)), pairs=args.pairs)
    print(against_sb3.report(SB3_FLOOR), flush=True)
    against_env = interleaved(f"{figure}: ours (double DQN, our default) vs the raw env",
                              "steps/s", ("ours", lambda: ours(args.steps, double=True)),
                              ("raw env, random actions", lambda: raw_env(args.steps)),
                              pairs=args.pairs)
    print(against_env.report(RAW_ENV_FLOOR), flush=True)
    print("\n".join(step_parts(args.steps)))


if __name__ == "__main__":
    main()
