"""``trainer study``: every catalog scenario x algorithms x seeds, then the results page."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

from dilemma_contract.catalog import default_catalog, get_scenario
from dilemma_contract.training_config import TrainConfig, read_config_file
from dilemma_contract.vocabulary import ALGORITHMS
from trainer.config_options import parse_algos, split_list

STUDY_STEPS = 10_000
"""Training steps per run: enough for 3-step returns on every scenario (junction-60 is the
slowest to settle), and the 160 runs still fit in 20 minutes on 2 idle cores (docs/results.md
states the time measured)."""
STUDY_EVAL_EPISODES = 100
STUDY_SEEDS = 10


def parse_scenarios(text: str) -> tuple[str, ...]:
    if text.strip() == "all":
        return tuple(default_catalog())
    ids = split_list(text)
    if not ids:
        raise ValueError("--scenarios: give 'all' or catalog ids separated by commas")
    return tuple(get_scenario(i).id for i in ids)


def base_config(args: argparse.Namespace) -> TrainConfig:
    """The study's budget, then the config file's fields, then --steps / --eval-episodes."""
    data = {"steps": STUDY_STEPS, "eval_episodes": STUDY_EVAL_EPISODES,
            **(read_config_file(args.config) if args.config else {})}
    if args.steps is not None:
        data["steps"] = args.steps
    if args.eval_episodes is not None:
        data["eval_episodes"] = args.eval_episodes
    return TrainConfig.from_dict(data)


def command_line(args: argparse.Namespace, base: TrainConfig) -> str:
    """The command that reproduces this study, every option spelled out."""
    words = ["trainer", "study", "--scenarios", args.scenarios, "--algos", args.algos,
             "--seeds", str(args.seeds), "--steps", str(base.steps),
             "--eval-episodes", str(base.eval_episodes), "--workers", str(args.workers),
             "--out", args.out, "--results", args.results]
    if args.readme:
        words += ["--readme", args.readme]
    if args.config:
        words += ["--config-file", args.config]
    return shlex.join(words)


def cmd_study(args: argparse.Namespace) -> int:
    from trainer.study import StudyPlan, run_study

    started = time.perf_counter()
    if args.seeds < 1 or args.workers < 1:
        raise ValueError("--seeds and --workers: must be at least 1")
    base = base_config(args)
    study = StudyPlan(scenarios=parse_scenarios(args.scenarios), algos=parse_algos(args.algos),
                      seeds=args.seeds, base=base, out=Path(args.out), workers=args.workers)
    summary = run_study(study, command_line(args, base), Path(args.results),
                        readme=Path(args.readme) if args.readme else None)
    for scenario in summary.scenarios:
        done = f"  done when: {scenario.done.text()}" if scenario.done else ""
        cells = "  ".join(f"{a.algo} {a.minimum_reward_mean:.3f} ± {a.minimum_reward_std:.3f}"
                          for a in scenario.algorithms)
        print(f"{scenario.scenario:24s} {cells}{done}")
    print(f"results: {Path(args.out) / 'results.md'} (copied to {args.results}); "
          f"summary: {Path(args.out) / 'summary.json'}; curves: {Path(args.out) / 'curves.html'}")
    record = summary.record
    print(f"wall time: {time.perf_counter() - started:.1f} s ({record.trained} runs trained, "
          f"{record.reused} reused)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="every scenario x algorithms x seeds, then the results "
                                     "page (summary.json, results.md, curves.html)")
    p.add_argument("--scenarios", default="all", help="'all' or catalog ids, comma-separated")
    p.add_argument("--algos", default=",".join(ALGORITHMS))
    p.add_argument("--seeds", type=int, default=STUDY_SEEDS, help="seeds 0..N-1 per algorithm")
    p.add_argument("--steps", type=int, default=None,
                   help=f"training steps per run (default: {STUDY_STEPS}, or the config file's)")
    p.add_argument("--eval-episodes", type=int, default=None,
                   help=f"noisy greedy evaluation episodes per run (default: "
                        f"{STUDY_EVAL_EPISODES}, or the config file's)")
    p.add_argument("--workers", type=int, default=2, help="runs trained at a time")
    p.add_argument("--out", default="runs/study", help="run directories and the report")
    p.add_argument("--results", default="docs/results.md", help="where results.md is copied")
    p.add_argument("--readme", default=None,
                   help="also fill this file's study block (between the study-results markers)")
    p.add_argument("--config-file", dest="config",
                   help="TOML or JSON file of further config fields (hyper-parameters)")
    p.set_defaults(func=cmd_study)
