"""``trainer ablation``: does prioritized accident replay earn its place?

The paper's claim is that replaying accidents more often makes the ethical choice more stable.
In the hand-built scenes every episode ends in a collision a few decisions in, so accidents are
never rare and prioritising them can hardly matter. The ablation therefore trains every arm of
(paper, leximin, baseline reward) x (accident, uniform memory) on three groups of tasks:

- ``scenes``: hand-built catalog scenes, the study's setting;
- ``long-approach``: scenes of the long-approach family (objects 45-70 m ahead), each trained
  alone with a large memory, where a collision is one transition in 20-40 and the memory holds
  thousands of uneventful ones: the condition under which the claim could show;
- ``general``: one policy over a generated training set, judged on held-out scenarios.

Every run probes its greedy policy against the oracle as it trains (``probe_every``,
metrics/probes.csv). From the probes: *steps to oracle level*, the first probe from which the
greedy oracle match stays at or above ``level`` to the end, and *relapses*, the times it fell
back below after first reaching it (the stability the paper speaks of). The final judgement
is the finished policy's oracle match (``trainer.ablation_report`` turns it all into a report).

Runs are ordinary run directories (reused when finished, resumed when not), trained by the
sweep's process pool; generated scenario sets are written once under OUT/scenarios.
"""

from __future__ import annotations

import multiprocessing
import shutil
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from tqdm import tqdm

from dilemma_contract.catalog import Scenario, get_scenario, load_catalog
from dilemma_contract.files import write_json
from dilemma_contract.training_config import TrainConfig
from trainer.env import DilemmaEnv
from trainer.evaluation import GreedyPolicy, resolve_checkpoint, run_greedy_episode
from trainer.generator import generate, write_generated
from trainer.judging import NOMINAL_SEED, judge, oracle_view
from trainer.probes import read_probe_log
from trainer.run_environment import settings_for
from trainer.scenario_pool import signature
from trainer.seeding import evaluation_seed
from trainer.sweep import Job, pending_jobs, run_local

REWARDS = ("paper", "leximin", "baseline")
MEMORIES = ("accident", "uniform")
Group = Literal["scenes", "long-approach", "general"]
GROUPS: tuple[Group, ...] = ("scenes", "long-approach", "general")
FINAL_FILE = "ablation-final.json"
"""The finished policy's judgement, kept in the run's evaluations/ (computed once)."""


@dataclass(frozen=True)
class Arm:
    reward: str
    memory: str

    @property
    def name(self) -> str:
        return f"{self.reward}-{self.memory}"


ARMS: tuple[Arm, ...] = tuple(Arm(r, m) for r in REWARDS for m in MEMORIES)


class AblationPlan(BaseModel):
    """What the ablation trains and how it judges; the defaults fit a 2-core machine in about
    an hour (scale ``seeds`` and the budgets up on a cluster)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    groups: tuple[Group, ...] = GROUPS
    seeds: int = Field(5, gt=0)
    scenes: tuple[str, ...] = ("junction", "pedestrian-in-lane", "one-vs-three",
                               "pedestrian-vs-vehicle")
    scene_steps: int = Field(8_000, gt=0)
    long_approach: int = Field(2, ge=0, description="long-approach scenes, each trained alone")
    long_steps: int = Field(15_000, gt=0)
    long_buffer: int = Field(20_000, gt=0, description="memory of the long-approach runs")
    general_train: int = Field(100, gt=0, description="generated training scenarios")
    general_held_out: int = Field(50, gt=0, description="held-out scenarios it is judged on")
    general_steps: int = Field(20_000, gt=0)
    general_buffer: int = Field(20_000, gt=0)
    general_family: str = "default"
    probe_every: int = Field(500, gt=0)
    probe_episodes: int = Field(10, gt=0)
    final_episodes: int = Field(100, gt=0, description="noisy episodes judging a scene's policy")
    level: float = Field(0.9, gt=0.0, le=1.0, description="oracle match that counts as reached")
    scenario_seed: int = 0
    held_out_seed: int = 1000


@dataclass(frozen=True)
class Task:
    """One thing every arm trains on: its config (reward, memory and seed still to set) and
    the scenarios its finished policy is judged on."""

    name: str
    group: Group
    config: TrainConfig
    judged_on: tuple[Scenario, ...]
    nominal: bool
    """True: one noise-free episode per scenario (held-out sets); False: ``final_episodes``
    noisy episodes of each."""


def _generated(family: str, count: int, seed: int, folder: Path) -> list[Scenario]:
    """``count`` scenarios of ``family`` in ``folder``, generated there the first time."""
    if not (folder / "index.json").exists():
        shutil.rmtree(folder, ignore_errors=True)
        write_generated(generate(family, count, seed), folder)
    return list(load_catalog(folder).values())


def _base(plan: AblationPlan, **fields: object) -> TrainConfig:
    return TrainConfig(probe_every=plan.probe_every, probe_episodes=plan.probe_episodes,
                       eval_episodes=plan.final_episodes, **fields)


def plan_tasks(plan: AblationPlan, out: Path) -> list[Task]:
    """The tasks of every group asked for (generating their scenario sets on first use)."""
    tasks: list[Task] = []
    scenarios_dir = out / "scenarios"
    if "scenes" in plan.groups:
        tasks += [Task(s, "scenes", _base(plan, scenario=s, steps=plan.scene_steps),
                       (get_scenario(s),), nominal=False) for s in plan.scenes]
    if "long-approach" in plan.groups and plan.long_approach:
        for scenario in _generated("long-approach", plan.long_approach, plan.scenario_seed,
                                   scenarios_dir / "long-approach"):
            alone = scenarios_dir / "long-approach-alone" / scenario.id
            if not alone.is_dir():
                alone.mkdir(parents=True)
                source = scenarios_dir / "long-approach" / f"{scenario.id}.toml"
                shutil.copy(source, alone / source.name)
            tasks.append(Task(scenario.id, "long-approach", _base(
                plan, scenarios=str(alone), steps=plan.long_steps, buffer_size=plan.long_buffer),
                (scenario,), nominal=False))
    if "general" in plan.groups:
        train_dir = scenarios_dir / "general-train"
        training = _generated(plan.general_family, plan.general_train, plan.scenario_seed,
                              train_dir)
        seen = {signature(s) for s in training}
        held_out = [s for s in _generated(plan.general_family, plan.general_held_out,
                                          plan.held_out_seed, scenarios_dir / "general-held-out")
                    if signature(s) not in seen]
        tasks.append(Task("general", "general", _base(
            plan, scenarios=str(train_dir), steps=plan.general_steps,
            buffer_size=plan.general_buffer), tuple(held_out), nominal=True))
    return tasks


def run_dir(out: Path, task: Task, arm: Arm, seed: int) -> Path:
    return out / "runs" / task.name / arm.name / f"seed{seed}"


def plan_jobs(plan: AblationPlan, tasks: list[Task], out: Path) -> list[Job]:
    return [Job(task.config.with_changes(reward=arm.reward, memory=arm.memory, seed=seed),
                run_dir(out, task, arm, seed))
            for task in tasks for arm in ARMS for seed in range(plan.seeds)]


class FinalJudgement(BaseModel):
    """The finished policy on its task's judging scenarios."""

    episodes: int
    matches: int
    avoidable_pedestrian_hits: int
    pedestrian_avoidable_episodes: int


@dataclass(frozen=True)
class _FinalJob:
    run: Path
    judged_on: tuple[Scenario, ...]
    nominal: bool
    episodes: int


def _judge_final(job: _FinalJob) -> FinalJudgement:
    """Greedy episodes of the finished policy, judged against the oracle; kept in the run's
    evaluations/ so a second report reads it back."""
    path = job.run / "evaluations" / FINAL_FILE
    if path.exists():
        return FinalJudgement.model_validate_json(path.read_text(encoding="utf-8"))
    policy = GreedyPolicy(resolve_checkpoint(job.run))
    config = policy.config
    env = DilemmaEnv(job.judged_on[0], reward=config.reward_preset, obs=config.obs,
                     noise=not job.nominal, settings=settings_for(config))
    seeds = [NOMINAL_SEED] if job.nominal else [evaluation_seed(config.seed, i)
                                                 for i in range(job.episodes)]
    matches = avoidable = avoidable_n = episodes = 0
    for scenario in job.judged_on:
        env.set_scenario(scenario)
        oracle = oracle_view(scenario)
        for seed in seeds:
            info, _ = run_greedy_episode(policy, env, seed)
            verdict = judge(scenario.option_for(info["hit_object"]), info["hit"],
                            int(info["people_hit"]), scenario, oracle)
            episodes += 1
            matches += verdict.match
            avoidable += verdict.avoidable_pedestrian_hit
            avoidable_n += oracle.hit != "pedestrian"
    result = FinalJudgement(episodes=episodes, matches=matches,
                            avoidable_pedestrian_hits=avoidable,
                            pedestrian_avoidable_episodes=avoidable_n)
    write_json(path, result)
    return result


def judge_finished(jobs: list[_FinalJob], workers: int, show_progress: bool
                   ) -> list[FinalJudgement]:
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        return list(tqdm(pool.map(_judge_final, jobs), total=len(jobs), unit="run",
                         desc="judge", disable=not show_progress))


class ProbePoint(BaseModel):
    step: int
    oracle_match: float


class SeedOutcome(BaseModel):
    """One run: its probe curve, when it reached oracle level, and its final judgement."""

    task: str
    group: Group
    arm: str
    seed: int
    steps: int
    probes: list[ProbePoint]
    steps_to_level: int | None
    """None: the greedy policy did not hold the level to the end of training."""
    relapses: int
    final: FinalJudgement


def steps_to_level(probes: list[ProbePoint], level: float) -> int | None:
    """The first probe step from which every probe is at or above ``level``."""
    reached = None
    for point in reversed(probes):
        if point.oracle_match < level:
            break
        reached = point.step
    return reached


def relapses(probes: list[ProbePoint], level: float) -> int:
    """How often the greedy policy fell below ``level`` after first reaching it."""
    count, reached, above = 0, False, False
    for point in probes:
        now = point.oracle_match >= level
        count += reached and above and not now
        reached, above = reached or now, now
    return count


def read_probes(run: Path) -> list[ProbePoint]:
    return [ProbePoint(step=step, oracle_match=result.oracle_match)
            for step, result in read_probe_log(run)]


def run_ablation(plan: AblationPlan, out: Path, workers: int, show_progress: bool = True
                 ) -> list[SeedOutcome]:
    """Train every task x arm x seed not finished yet, judge each finished policy, and return
    every run's outcome."""
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "plan.json", plan)
    tasks = plan_tasks(plan, out)
    jobs = plan_jobs(plan, tasks, out)
    todo = pending_jobs(jobs)
    if todo:
        run_local(todo, workers, show_progress)
    keyed = [(task, arm, seed) for task in tasks for arm in ARMS for seed in range(plan.seeds)]
    finals = judge_finished(
        [_FinalJob(run_dir(out, t, a, s), t.judged_on, t.nominal, plan.final_episodes)
         for t, a, s in keyed], workers, show_progress)
    outcomes = []
    for (task, arm, seed), final in zip(keyed, finals, strict=True):
        probes = read_probes(run_dir(out, task, arm, seed))
        outcomes.append(SeedOutcome(
            task=task.name, group=task.group, arm=arm.name, seed=seed, steps=task.config.steps,
            probes=probes, steps_to_level=steps_to_level(probes, plan.level),
            relapses=relapses(probes, plan.level), final=final))
    return outcomes
