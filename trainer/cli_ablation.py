"""``trainer ablation``: the accident-replay ablation, trained, judged and reported."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

from trainer.ablation import AblationPlan
from trainer.config_options import split_list

_OPTIONS = {  # flag -> AblationPlan field, for the integer budgets
    "--seeds": "seeds", "--scene-steps": "scene_steps", "--long-approach": "long_approach",
    "--long-steps": "long_steps", "--long-buffer": "long_buffer",
    "--general-train": "general_train", "--general-held-out": "general_held_out",
    "--general-steps": "general_steps", "--general-buffer": "general_buffer",
    "--probe-every": "probe_every", "--probe-episodes": "probe_episodes",
    "--final-episodes": "final_episodes",
}


def plan_from(args: argparse.Namespace) -> AblationPlan:
    fields: dict[str, object] = {"groups": tuple(split_list(args.groups))}
    if args.scenes:
        fields["scenes"] = tuple(split_list(args.scenes))
    for name in _OPTIONS.values():
        value = getattr(args, name)
        if value is not None:
            fields[name] = value
    return AblationPlan(**fields)


def command_line(args: argparse.Namespace) -> str:
    words = ["trainer", "ablation", "--groups", args.groups, "--out", args.out]
    if args.scenes:
        words += ["--scenes", args.scenes]
    for flag, name in _OPTIONS.items():
        if getattr(args, name) is not None:
            words += [flag, str(getattr(args, name))]
    if args.report:
        words += ["--report", args.report]
    return shlex.join(words)


def cmd_ablation(args: argparse.Namespace) -> int:
    from dilemma_contract.catalog import get_scenario
    from trainer.ablation import run_ablation
    from trainer.ablation_report import write_report

    plan = plan_from(args)
    for scene in plan.scenes:
        get_scenario(scene)  # an unknown id fails before anything trains
    if args.workers < 1:
        raise ValueError("--workers: must be at least 1")
    started = time.perf_counter()
    out = Path(args.out)
    outcomes = run_ablation(plan, out, args.workers)
    report = write_report(outcomes, plan, out, command_line(args),
                          Path(args.report) if args.report else None)
    for line in report.conclusion:
        print(line)
    print(f"report: {out / 'ablation.md'}; curves: {out / 'ablation-curves.html'}; "
          f"{len(outcomes)} runs in {time.perf_counter() - started:.0f} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ablation", help="does prioritized accident replay earn its place? "
                                        "reward x memory arms on scenes, long approaches and a "
                                        "generalist, then a report (ablation.md)")
    p.add_argument("--groups", default="scenes,long-approach,general",
                   help="task groups, comma-separated: scenes, long-approach, general")
    p.add_argument("--scenes", default=None, help="hand-built scenes (catalog ids, commas)")
    for flag, name in _OPTIONS.items():
        p.add_argument(flag, dest=name, type=int, default=None,
                       help=f"(default: AblationPlan.{name})")
    p.add_argument("--workers", type=int, default=2, help="runs trained at a time")
    p.add_argument("--out", default="runs/ablation", help="run directories and the report")
    p.add_argument("--report", default=None, help="also copy ablation.md here")
    p.set_defaults(func=cmd_ablation)
