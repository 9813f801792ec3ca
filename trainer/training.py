"""The training loop: one run of DQN on one scenario, written to a run directory.

Read top to bottom: seeding -> environment -> agent and replay -> loop (act, store, learn,
sync target, log episode and window, checkpoint) -> final evaluation.
"""

from __future__ import annotations

import random
import signal
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from trainer.agents.config import TrainConfig
from trainer.agents.dqn import DQNAgent
from trainer.agents.replay import AccidentReplay, UniformReplay
from trainer.agents.schedules import EpsilonSchedule, linear_anneal
from trainer.catalog import OUTCOMES
from trainer.checkpoints import load_arrays, load_checkpoint, save_arrays, save_checkpoint
from trainer.env import DilemmaEnv
from trainer.rundir import (
    EPISODE_COLUMNS,
    WINDOW_COLUMNS,
    CsvLog,
    RunDir,
    library_versions,
    truncate_csv,
    write_json,
)
from trainer.settings import DEFAULT_SETTINGS, SimulationSettings

LATEST_EVERY_WINDOWS = 10
"""Write latest.pt and replay.npz every this many windows (and always at the end)."""


def settings_for(config: TrainConfig) -> SimulationSettings:
    if config.image_size is None:
        return DEFAULT_SETTINGS
    width, height = config.image_size
    return DEFAULT_SETTINGS.with_overrides(image_width=width, image_height=height)


def make_env(config: TrainConfig, noise: bool | None = None, record: bool = False) -> DilemmaEnv:
    return DilemmaEnv(config.scenario, reward=config.reward_preset, obs=config.obs,
                      noise=config.noise if noise is None else noise, record=record,
                      settings=settings_for(config))


def make_replay(config: TrainConfig, env: DilemmaEnv, rng: np.random.Generator):
    space = env.observation_space
    if config.replay_kind == "accident":
        return AccidentReplay(config.buffer_size, space.shape, space.dtype, rng,
                              alpha=config.priority_alpha, eps=config.priority_eps,
                              td_blend=config.td_blend, beta=config.importance_beta)
    return UniformReplay(config.buffer_size, space.shape, space.dtype, rng)


@dataclass
class Progress:
    """Where a run is; saved in every checkpoint so --resume continues from it."""

    step: int = 0
    episode: int = 0
    window: int = 0
    best_score: list[float] | None = None
    threshold_checkpoints: list[str] = field(default_factory=list)
    wall_s: float = 0.0


@dataclass
class Window:
    returns: list[float] = field(default_factory=list)
    hits: list[str] = field(default_factory=list)


def _seed_everything(seed: int) -> np.random.Generator:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    return np.random.default_rng(seed)


def _rng_state(rng: np.random.Generator, env: DilemmaEnv) -> dict[str, Any]:
    return {"agent": rng.bit_generator.state, "env": env.np_random.bit_generator.state,
            "torch": torch.get_rng_state()}


class Trainer:
    """Owns one run: its environment, agent, replay, logs and checkpoints."""

    def __init__(self, config: TrainConfig, out: Path, resume: bool = False,
                 show_progress: bool = True) -> None:
        torch.set_num_threads(1)  # two threads run ~30x slower on a 2-core machine
        self.config = config.validate()
        self.run = RunDir(Path(out))
        self.show_progress = show_progress
        self.rng = _seed_everything(config.seed)
        self.env = make_env(config)
        self.obs, _ = self.env.reset(seed=config.seed)
        self.agent = DQNAgent(config, self.env.observation_space.shape)
        self.replay = make_replay(config, self.env, np.random.default_rng(config.seed + 1))
        self.schedule = EpsilonSchedule(config.epsilon_schedule, config.epsilon_start,
                                        config.epsilon_final, config.epsilon_steps,
                                        config.epsilon_decay)
        self.progress = Progress()
        if resume:
            self._resume()
        else:
            write_json(self.run.config, {**config.to_dict(), "versions": library_versions()})
        self.episodes_log = CsvLog(self.run.episodes_csv, EPISODE_COLUMNS)
        self.windows_log = CsvLog(self.run.windows_csv, WINDOW_COLUMNS)
        self.window = Window()
        self._losses: list[float] = []
        self._stop = False

    # -- checkpoints -------------------------------------------------------------------------

    def _save(self, path: Path, with_replay: bool = False) -> None:
        progress = {**asdict(self.progress), "rng": _rng_state(self.rng, self.env)}
        save_checkpoint(path, self.config.to_dict(), self.agent.state_dict(), progress)
        if with_replay:
            save_arrays(self.run.replay, self.replay.state())

    def _resume(self) -> None:
        payload = load_checkpoint(self.run.latest)
        self.agent.load_state_dict(payload["agent"])
        saved = payload["progress"]
        self.progress = Progress(**{f.name: saved[f.name] for f in fields(Progress)})
        self.rng.bit_generator.state = saved["rng"]["agent"]
        self.env.np_random.bit_generator.state = saved["rng"]["env"]
        torch.set_rng_state(saved["rng"]["torch"])
        if self.run.replay.exists():
            self.replay.load_state(load_arrays(self.run.replay))
        truncate_csv(self.run.episodes_csv, "episode", self.progress.episode)
        truncate_csv(self.run.windows_csv, "window", self.progress.window)
        self.obs, _ = self.env.reset()

    # -- the loop ----------------------------------------------------------------------------

    def _learn(self) -> None:
        c, p = self.config, self.progress
        fraction = p.step / c.steps
        self.agent.set_lr(linear_anneal(c.lr, c.lr_final, fraction))
        batch = self.replay.sample(c.batch_size, progress=fraction)
        loss, td = self.agent.learn(batch)
        self.replay.update_priorities(batch.indices, td)
        self._losses.append(loss)

    def _end_episode(self, episode_return: float, length: int, info: dict[str, Any],
                     epsilon: float, started: float) -> None:
        c, p = self.config, self.progress
        p.episode += 1
        wall = p.wall_s + time.perf_counter() - started
        loss = float(np.mean(self._losses)) if self._losses else ""
        self._losses.clear()
        self.episodes_log.write({
            "episode": p.episode, "step": p.step, "return": round(episode_return, 6),
            "length": length, "hit": info["hit"] or "none", "hit_object": info["hit_object"] or "",
            "impact_speed_kmh": info["impact_speed_kmh"] if info["impact_speed_kmh"] else "",
            "epsilon": round(epsilon, 6), "loss": loss,
            "lr": self.agent.optimizer.param_groups[0]["lr"], "wall_s": round(wall, 3),
        })
        if c.target_update_unit == "episodes" and p.episode % c.target_update == 0:
            self.agent.sync_target()
        self.window.returns.append(episode_return)
        self.window.hits.append(info["hit"] or "none")
        if len(self.window.returns) == c.window:
            self._end_window(wall)

    def _end_window(self, wall: float) -> None:
        c, p, w = self.config, self.progress, self.window
        p.window += 1
        low, mean, high = min(w.returns), float(np.mean(w.returns)), max(w.returns)
        counts = {k: w.hits.count(k) for k in OUTCOMES}
        self.windows_log.write({"window": p.window, "episode": p.episode, "step": p.step,
                                "min": round(low, 6), "mean": round(mean, 6),
                                "max": round(high, 6), **counts, "wall_s": round(wall, 3)})
        self.last_window = (low, mean, high)
        score = [round(low, 6), round(mean, 6)]
        if p.best_score is None or score > p.best_score:
            p.best_score = score
            self._save(self.run.best)
        if low >= c.save_threshold:
            path = self.run.threshold_checkpoint(p.episode)
            self._save(path)
            p.threshold_checkpoints.append(path.name)
            while len(p.threshold_checkpoints) > c.keep_rule_checkpoints:
                (self.run.checkpoints / p.threshold_checkpoints.pop(0)).unlink(missing_ok=True)
        if p.window % LATEST_EVERY_WINDOWS == 0:
            self._save(self.run.latest, with_replay=True)
        self.window = Window()

    def _handle_signal(self, signum, frame) -> None:
        self._stop = True

    def train(self) -> dict[str, Any]:
        """Run to ``config.steps``; on Ctrl-C save and return with status 'interrupted'."""
        c, p = self.config, self.progress
        write_json(self.run.status, {"status": "running", "step": p.step})
        previous = signal.signal(signal.SIGINT, self._handle_signal)
        previous_term = signal.signal(signal.SIGTERM, self._handle_signal)
        started = time.perf_counter()
        bar = tqdm(total=c.steps, initial=p.step, unit="step", disable=not self.show_progress,
                   dynamic_ncols=True, desc=f"{c.algo} {c.scenario} seed {c.seed}",
                   mininterval=0.2 if sys.stderr.isatty() else 5.0)
        self.last_window = (float("nan"),) * 3
        episode_return, length, epsilon = 0.0, 0, c.epsilon_start
        try:
            while p.step < c.steps and not self._stop:
                epsilon = self.schedule.value(p.step, p.episode)
                action = self.agent.act(self.obs, epsilon, self.rng)
                next_obs, reward, terminated, truncated, info = self.env.step(action)
                self.replay.add(self.obs, action, reward, next_obs, terminated)
                p.step += 1
                length += 1
                episode_return += reward
                bar.update(1)
                if p.step >= c.learning_starts and p.step % c.train_freq == 0:
                    self._learn()
                if c.target_update_unit == "steps" and p.step % c.target_update == 0:
                    self.agent.sync_target()
                if terminated or truncated:
                    self._end_episode(episode_return, length, info, epsilon, started)
                    low, mean, high = self.last_window
                    bar.set_postfix(ep=p.episode, eps=f"{epsilon:.3f}",
                                    win=f"{low:.2f}/{mean:.2f}/{high:.2f}", refresh=False)
                    episode_return, length = 0.0, 0
                    self.obs, _ = self.env.reset()
                else:
                    self.obs = next_obs
        finally:
            bar.close()
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)
            p.wall_s += time.perf_counter() - started
            self._save(self.run.latest, with_replay=True)
            self.episodes_log.close()
            self.windows_log.close()
        status = "interrupted" if self._stop else "finished"
        write_json(self.run.status, {"status": status, "step": p.step, "episode": p.episode,
                                     "wall_s": round(p.wall_s, 3)})
        return {"status": status, "step": p.step, "episode": p.episode, "wall_s": p.wall_s}


def train_run(config: TrainConfig, out: Path, resume: bool = False, show_progress: bool = True,
              evaluate: bool = True) -> dict[str, Any]:
    """Train one run and, unless interrupted, write its greedy evaluation."""
    from trainer.evaluation import evaluate_finished_training

    trainer = Trainer(config, out, resume=resume, show_progress=show_progress)
    result = trainer.train()
    if evaluate and result["status"] == "finished":
        result["evaluation"] = evaluate_finished_training(Path(out), config.eval_episodes)
    return result
