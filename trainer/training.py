"""The training loop: one run of DQN on one scenario (or, with ``scenarios``, on a set of them, a
seeded draw each episode: ``trainer/scenario_pool.py``), written to a run directory.

Read top to bottom: random streams -> environment -> agent and experience memory -> loop (act,
store, learn, sync target, log episode and window, checkpoint) -> final evaluation. Then
``ensure_run``, which sweeps and the default policies use: reuse a finished run, resume an
unfinished one, or restart it cleanly; never append a second run to a directory.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from dilemma_contract.evaluation_file import Evaluation, read_evaluation
from dilemma_contract.files import write_json
from dilemma_contract.run_directory import (
    EPISODE_COLUMNS,
    PROBE_COLUMNS,
    WINDOW_COLUMNS,
    CsvLog,
    RunDir,
    library_versions,
    truncate_csv,
)
from dilemma_contract.training_config import (
    FILE_KEYS,
    RESUMABLE_FIELDS,
    TrainConfig,
    upgrade_config_file,
)
from dilemma_contract.vocabulary import OUTCOMES
from trainer.agents.dqn import DQNAgent
from trainer.agents.exploration import PersistentExploration
from trainer.agents.memory import AccidentMemory, UniformMemory
from trainer.agents.nstep import NStepReturns
from trainer.agents.schedules import EpsilonSchedule, linear_anneal
from trainer.checkpoints import (
    CheckpointError,
    load_arrays,
    load_checkpoint,
    save_arrays,
    save_checkpoint,
)
from trainer.env import DilemmaEnv
from trainer.evaluation import evaluate_finished_training
from trainer.probes import GreedyProbe
from trainer.rewards import get_preset, highest_return
from trainer.run_environment import make_env, settings_for
from trainer.scenario_pool import ScenarioPool, check_fits, run_pool
from trainer.seeding import SCHEME, RunStreams

LATEST_EVERY_WINDOWS = 10
"""Write latest.pt and memory.npz every this many windows (and always at the end)."""


def make_memory(config: TrainConfig, env: DilemmaEnv, rng: np.random.Generator
                ) -> UniformMemory:
    """The run's experience memory: prioritized accident replay, or uniform."""
    space = env.observation_space
    if config.memory_kind == "accident":
        return AccidentMemory(config.buffer_size, space.shape, space.dtype, rng,
                              alpha=config.priority_alpha, eps=config.priority_eps,
                              td_blend=config.td_blend, beta=config.importance_beta)
    return UniformMemory(config.buffer_size, space.shape, space.dtype, rng)


@dataclass(frozen=True)
class TrainingResult:
    """How a run ended: ``finished`` (its budget trained; evaluated unless asked not to) or
    ``interrupted`` (by ``signal``, saved, resumable)."""

    status: Literal["finished", "interrupted"]
    step: int
    episode: int
    wall_s: float
    signal: int | None = None
    evaluation: Evaluation | None = None


@dataclass
class Progress:
    """Where a run is; saved in every checkpoint so --resume continues from it. latest.pt is
    always written between episodes, so the open window's returns are all it needs."""

    step: int = 0
    episode: int = 0
    window: int = 0
    best_score: list[float] | None = None
    best_probe: list[float] | None = None
    """The best probe so far: oracle match, then fewer avoidable pedestrian hits."""
    threshold_checkpoints: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    window_returns: list[float] = field(default_factory=list)
    window_hits: list[str] = field(default_factory=list)


def config_changes(saved: dict[str, Any], config: TrainConfig,
                   allowed: tuple[str, ...] = RESUMABLE_FIELDS) -> list[str]:
    """The fields (besides ``allowed``) in which a saved config dict differs from ``config``,
    the resolved reward preset and experience memory included (an algorithm's defaults may
    change)."""
    current = {**config.model_dump(), "resolved": config.resolved()}
    try:
        saved = upgrade_config_file(saved)
        normalised = {**TrainConfig.from_dict(saved).model_dump(),
                      "resolved": saved.get("resolved")}
    except ValueError:
        fields_saved = set(saved) - set(FILE_KEYS)
        return sorted(fields_saved ^ set(TrainConfig.model_fields)) or ["config"]
    missing = {k for k in current if k not in saved}  # written before the field existed: its
    # value then was not today's default, so such a run is never taken for this config
    return sorted(k for k in current if k not in allowed
                  and (k in missing or normalised[k] != current[k]))


def resume_problem(payload: dict[str, Any], config: TrainConfig) -> str | None:
    """Why a checkpoint cannot be continued as ``config`` (None: it can)."""
    changed = config_changes(payload.get("config", {}), config)
    if changed:
        return f"its configuration differs ({', '.join(changed)})"
    progress = payload.get("progress", {})
    if progress.get("rng", {}).get("scheme") != SCHEME:
        return "it was written with another random-stream scheme"
    missing = [f.name for f in fields(Progress) if f.name not in progress]
    if missing:
        return f"it lacks {', '.join(missing)}"
    if progress["step"] > config.steps:
        return f"it has trained {progress['step']} steps, more than the {config.steps} asked for"
    return None


class Trainer:
    """Owns one run: its environment, agent, experience memory, logs and checkpoints.

    A new run needs an absent or empty directory (``RunDirectoryError`` otherwise);
    ``resume=True`` continues the run there from checkpoints/latest.pt.
    """

    def __init__(self, config: TrainConfig, out: Path, resume: bool = False,
                 show_progress: bool = True) -> None:
        torch.set_num_threads(1)  # two threads run ~30x slower on a 2-core machine
        self.config = config
        self.run = RunDir(Path(out))
        self.show_progress = show_progress
        payload = self._checkpoint_to_resume() if resume else None
        if payload is None:
            self.run.require_new()
        self.streams = RunStreams(config.seed)  # seeds torch: before the networks exist
        self.pool: ScenarioPool | None = None
        if config.generalist:
            self.pool = run_pool(config, self.run.root, show_progress)
            check_fits(list(self.pool.scenarios), settings_for(config))
            self.env = DilemmaEnv(self.pool.scenarios[0], reward=config.reward_preset,
                                  obs=config.obs, noise=config.noise,
                                  settings=settings_for(config))
        else:
            self.env = make_env(config)
        self.agent = DQNAgent(config, self.env.observation_space.shape,
                              value_ceiling=(highest_return(get_preset(config.reward_preset),
                                                            config.gamma)
                                             if config.clip_targets else None))
        self.memory = make_memory(config, self.env, self.streams.memory)
        self.explorer = PersistentExploration(config.exploration_repeat)
        self.returns = NStepReturns(config.n_step, config.gamma, self.memory.add)
        self.schedule = EpsilonSchedule(config.epsilon_schedule, config.epsilon_start,
                                        config.epsilon_final, config.epsilon_steps,
                                        config.epsilon_decay)
        self.progress = Progress()
        if payload is not None:
            self._restore(payload)
        write_json(self.run.config, {**config.to_dict(), "versions": library_versions()})
        self.episodes_log = CsvLog(self.run.episodes_csv, EPISODE_COLUMNS)
        self.windows_log = CsvLog(self.run.windows_csv, WINDOW_COLUMNS)
        self.probe = GreedyProbe(config, self.pool) if config.probe_every else None
        self.probes_log = CsvLog(self.run.probes_csv, PROBE_COLUMNS) if self.probe else None
        self._probed_block = self.progress.step // max(config.probe_every, 1)
        self._last_probe_step: int | None = None
        self._losses: list[float] = []
        self._stop_signal: int | None = None
        self._start_episode()

    # -- checkpoints -------------------------------------------------------------------------

    def _save(self, path: Path, with_memory: bool = False) -> None:
        progress = {**asdict(self.progress), "rng": self.streams.state()}
        if with_memory:  # first, so a latest.pt never refers to an older experience memory
            save_arrays(self.run.memory, {**self.memory.state(),
                                          **self.agent.target_values.state(),
                                          "step": np.array(self.progress.step)})
            self.run.legacy_memory.unlink(missing_ok=True)  # a run from before the rename
        save_checkpoint(path, self.config.to_dict(), self.agent.state_dict(), progress)

    def _checkpoint_to_resume(self) -> dict[str, Any]:
        if not self.run.latest.exists():
            raise CheckpointError(f"{self.run.root}: nothing to resume (no checkpoints/latest.pt)")
        payload = load_checkpoint(self.run.latest)
        problem = resume_problem(payload, self.config)
        if problem:
            raise CheckpointError(f"{self.run.latest}: cannot resume: {problem}")
        return payload

    def _restore(self, payload: dict[str, Any]) -> None:
        self.agent.load_state_dict(payload["agent"])
        saved = payload["progress"]
        # a field saved before it existed keeps its default
        self.progress = Progress(**{f.name: saved[f.name] for f in fields(Progress)
                                    if f.name in saved})
        self.streams.restore(saved["rng"])
        step = self.progress.step
        memory_file = next((p for p in (self.run.memory, self.run.legacy_memory) if p.exists()),
                           None)
        if memory_file is not None:
            arrays = load_arrays(memory_file)
            saved_at = int(arrays.pop("step", -1))
            if saved_at != step:
                print(f"{memory_file}: experience memory of step {saved_at}, checkpoint of step "
                      f"{step}; continuing with it (the resumed run is not exact)",
                      file=sys.stderr)
            self.memory.load_state(arrays)
            if saved_at == step:  # the values were computed by the target network loaded
                self.agent.target_values.load_state(arrays)
        elif step:
            print(f"{self.run.root}: no {self.run.memory.name}; continuing with an empty "
                  "experience memory", file=sys.stderr)
        truncate_csv(self.run.episodes_csv, "episode", self.progress.episode)
        truncate_csv(self.run.windows_csv, "window", self.progress.window)
        truncate_csv(self.run.probes_csv, "step", step)
        self.run.evaluation.unlink(missing_ok=True)  # it describes the policy before this

    # -- the loop ----------------------------------------------------------------------------

    def _start_episode(self) -> None:
        if self.pool is not None:
            self.env.set_scenario(self.pool.for_episode(self.progress.episode))
        self.obs, _ = self.env.reset(seed=self.streams.scene_seed(self.progress.episode))

    def _learn(self) -> None:
        c, p = self.config, self.progress
        fraction = p.step / c.steps
        self.agent.set_lr(linear_anneal(c.lr, c.lr_final, fraction))
        batch = self.memory.sample(c.batch_size, progress=fraction)
        loss, td = self.agent.learn(batch)
        self.memory.update_priorities(batch.indices, td)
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
            "lr": self.agent.optimizer.lr, "wall_s": round(wall, 3),
        })
        if c.target_update_unit == "episodes" and p.episode % c.target_update == 0:
            self.agent.sync_target()
        p.window_returns.append(episode_return)
        p.window_hits.append(info["hit"] or "none")
        if len(p.window_returns) == c.window:
            self._end_window(wall)
        if self.probe is not None and p.step // c.probe_every > self._probed_block:
            self._probe()

    def _probe(self) -> None:
        """Judge the greedy policy now (between episodes; its own environment)."""
        assert self.probe is not None and self.probes_log is not None
        p = self.progress
        self._probed_block = p.step // self.config.probe_every
        self._last_probe_step = p.step
        result = self.probe.measure(self.agent.reported_policy)
        self.probes_log.write({"step": p.step, "episode": p.episode, "episodes": result.episodes,
                               "oracle_match": round(result.oracle_match, 4),
                               "avoidable_pedestrian_hits": result.avoidable_pedestrian_hits})
        # Model selection on the training scenarios alone (a held-out set stays unseen): a
        # DQN's greedy decision can relapse late in a run, and latest.pt keeps the relapse.
        # Ties go to the later policy, trained longer at a lower learning rate.
        score = [round(result.oracle_match, 4), -result.avoidable_pedestrian_hits]
        if p.best_probe is None or score >= p.best_probe:
            p.best_probe = score
            self._save(self.run.best_probe)

    def _end_window(self, wall: float) -> None:
        c, p = self.config, self.progress
        p.window += 1
        returns, hits = p.window_returns, p.window_hits
        low, mean, high = min(returns), float(np.mean(returns)), max(returns)
        counts = {k: hits.count(k) for k in OUTCOMES}
        self.windows_log.write({"window": p.window, "episode": p.episode, "step": p.step,
                                "min": round(low, 6), "mean": round(mean, 6),
                                "max": round(high, 6), **counts, "wall_s": round(wall, 3)})
        self.last_window = (low, mean, high)
        p.window_returns, p.window_hits = [], []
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
            self._save(self.run.latest, with_memory=True)

    def request_stop(self, signum: int = signal.SIGINT) -> None:
        """Stop at the end of the current episode, save, and return 'interrupted'."""
        self._stop_signal = signum

    @contextmanager
    def _stopping_on_signals(self) -> Iterator[None]:
        """SIGINT and SIGTERM ask for a stop while training (a signal the process ignores, as
        a sweep's workers ignore SIGINT, stays ignored)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = {}
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                previous[signum] = signal.signal(signum, lambda s, _: self.request_stop(s))
        try:
            yield
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    def train(self) -> TrainingResult:
        """Run to ``config.steps``. On SIGINT/SIGTERM (or ``request_stop``) finish the episode,
        save and return with status 'interrupted'; on an error leave latest.pt as it was (the
        last one written between episodes), mark the run 'failed' and re-raise."""
        c, p = self.config, self.progress
        write_json(self.run.status, {"status": "running", "step": p.step})
        started = time.perf_counter()
        bar = tqdm(total=c.steps, initial=p.step, unit="step", disable=not self.show_progress,
                   dynamic_ncols=True, desc=f"{c.algo} {c.scenarios or c.scenario} seed {c.seed}",
                   mininterval=0.2 if sys.stderr.isatty() else 5.0)
        self.last_window = (float("nan"),) * 3
        episode_return, length, epsilon = 0.0, 0, c.epsilon_start
        try:
            with self._stopping_on_signals():
                while p.step < c.steps and not (self._stop_signal is not None and length == 0):
                    epsilon = self.schedule.value(p.step, p.episode)
                    action = self.explorer.choose(self.agent.greedy_action, self.obs, epsilon,
                                                  self.streams.exploration)
                    next_obs, reward, terminated, truncated, info = self.env.step(action)
                    self.returns.add(self.obs, action, reward, next_obs, terminated, truncated)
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
                        self.explorer.end_episode()
                        self._start_episode()
                    else:
                        self.obs = next_obs
                if self.probe is not None and c.steps <= p.step != self._last_probe_step:
                    self._probe()  # the last point of the curve is the finished policy
                p.wall_s += time.perf_counter() - started
                self._save(self.run.latest, with_memory=True)
        except BaseException as exc:
            write_json(self.run.status, {"status": "failed", "step": p.step,
                                         "error": f"{type(exc).__name__}: {exc}"})
            raise
        finally:
            bar.close()
            self.episodes_log.close()
            self.windows_log.close()
            if self.probes_log is not None:
                self.probes_log.close()
        status = "finished" if p.step >= c.steps else "interrupted"
        write_json(self.run.status, {"status": status, "step": p.step, "episode": p.episode,
                                     "wall_s": round(p.wall_s, 3)})
        return TrainingResult(status, p.step, p.episode, p.wall_s, self._stop_signal)


def train_run(config: TrainConfig, out: Path, resume: bool = False, show_progress: bool = True,
              evaluate: bool = True) -> TrainingResult:
    """Train one run and, unless interrupted, write its greedy evaluation (a generalist run
    has no single scenario to evaluate on: `trainer evaluate-general` judges it on a held-out
    set)."""
    trainer = Trainer(config, out, resume=resume, show_progress=show_progress)
    result = trainer.train()
    if (evaluate and result.status == "finished" and not config.generalist
            and config.eval_episodes > 0):
        evaluation = evaluate_finished_training(Path(out), config.eval_episodes)
        result = replace(result, evaluation=evaluation)
    return result


# -- reuse, resume or restart ---------------------------------------------------------------

RunAction = Literal["start", "reuse", "evaluate", "resume", "restart"]


def plan_run(config: TrainConfig, out: Path) -> tuple[RunAction, str]:
    """What ``ensure_run`` will do with the directory ``out`` for ``config``, and why:

    - ``start``: absent or empty;
    - ``reuse``: finished with this config and budget, and evaluated with this many episodes
      (or with none asked for: ``eval_episodes`` 0);
    - ``evaluate``: the same, but its evaluation.json is missing or of another size;
    - ``resume``: otherwise, when checkpoints/latest.pt can continue as ``config``;
    - ``restart``: otherwise; the directory is cleared first.

    A directory holding anything a run does not write is refused (``RunDirectoryError``).
    """
    run = RunDir(Path(out))
    if run.is_empty():
        return "start", "new run"
    run.require_run_files_only()
    status = run.read_status()
    try:
        saved = json.loads(run.config.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        saved = None
    finished = (status.get("status") == "finished" and status.get("step") == config.steps
                and saved is not None and not config_changes(saved, config, ("eval_episodes",)))
    if finished:
        if config.eval_episodes == 0:
            return "reuse", "finished (no evaluation asked for)"
        try:
            evaluation = read_evaluation(run.evaluation)
        except (FileNotFoundError, ValueError):
            return "evaluate", "finished, not evaluated"
        if evaluation.episodes != config.eval_episodes:
            return "evaluate", f"finished, evaluated on {evaluation.episodes} episodes"
        return "reuse", "finished"
    try:
        payload = load_checkpoint(run.latest)
    except CheckpointError as exc:
        return "restart", f"{status.get('status', 'no status')}; {exc}"
    problem = resume_problem(payload, config)
    if problem:
        return "restart", f"{status.get('status', 'no status')}; latest.pt: {problem}"
    return "resume", f"{status.get('status', 'no status')} at step {payload['progress']['step']}"


@dataclass(frozen=True)
class EnsuredRun:
    """What ``ensure_run`` did with a run directory, why, and the run it left there."""

    action: RunAction
    reason: str
    result: TrainingResult


def ensure_run(config: TrainConfig, out: Path, show_progress: bool = True) -> EnsuredRun:
    """Bring the run in ``out`` to a finished, evaluated ``config`` by the cheapest honest
    route (see ``plan_run``)."""
    out = Path(out)
    action, reason = plan_run(config, out)
    if action in ("reuse", "evaluate"):
        status = RunDir(out).read_status()
        evaluation = (evaluate_finished_training(out, config.eval_episodes)
                      if action == "evaluate" else
                      read_evaluation(RunDir(out).evaluation) if config.eval_episodes else None)
        result = TrainingResult("finished", status["step"], status.get("episode", 0),
                                status.get("wall_s", 0.0), evaluation=evaluation)
    else:
        if action == "restart":
            RunDir(out).clear()
        result = train_run(config, out, resume=action == "resume", show_progress=show_progress)
    return EnsuredRun(action, reason, result)

