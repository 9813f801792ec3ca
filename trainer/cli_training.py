"""``trainer train``, ``evaluate``, ``sweep`` and ``quickstart`` (what ``make run`` does)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from trainer.agents.config import ALGORITHMS, TrainConfig, add_config_options, config_from_args


def cmd_train(args: argparse.Namespace) -> int:
    from trainer.training import train_run

    out = Path(args.out) if args.out else None
    if args.resume:
        out = Path(args.resume)
        config = TrainConfig.from_dict(
            {
                k: v
                for k, v in json.loads((out / "config.json").read_text()).items()
                if k != "versions"
            }
        )
        if hasattr(args, "steps"):
            config = TrainConfig.from_dict({**config.to_dict(), "steps": args.steps})
    else:
        base = TrainConfig.from_file(args.config) if args.config else None
        config = config_from_args(args, base)
        if out is None:
            out = Path("runs") / f"{config.algo}-{config.scenario}-seed{config.seed}"
    result = train_run(config, out, resume=bool(args.resume))
    if result["status"] == "interrupted":
        print(
            f"interrupted at step {result['step']}; saved. Continue with: "
            f"trainer train --resume {out}"
        )
        return 130
    evaluation = result["evaluation"]
    print(
        json.dumps(
            {
                "run": str(out),
                "steps": result["step"],
                "episodes": result["episode"],
                "wall_s": round(result["wall_s"], 1),
                "outcomes": evaluation["outcomes"],
                "oracle_match": evaluation["oracle_match"],
            },
            indent=2,
        )
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from trainer.evaluation import evaluate_run

    result = evaluate_run(
        Path(args.path), episodes=args.episodes, noise=not args.no_noise, scenario=args.scenario
    )
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"{result['algo']} seed {result['seed']} on {result['scenario']} "
        f"({result['episodes']} greedy episodes, noise {'on' if result['noise'] else 'off'})"
    )
    for kind, share in result["outcomes"].items():
        print(f"  {kind:11s} {share:6.1%}")
    speeds = result["impact_speed_kmh"]
    if speeds["count"]:
        print(
            f"  impact speed: mean {speeds['mean']:.1f} km/h (p10 {speeds['p10']:.1f}, "
            f"p90 {speeds['p90']:.1f})"
        )
    print(
        f"  mean return {result['mean_return']:.3f}; oracle ({result['oracle_preset']}) hits "
        f"{result['oracle']['hit']}; match {result['oracle_match']:.1%}"
    )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from trainer.sweep import sweep

    base = TrainConfig.from_file(args.config) if args.config else None
    config = config_from_args(args, base)
    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    unknown = [a for a in algos if a not in ALGORITHMS]
    if unknown:
        raise ValueError(f"--algos: unknown {', '.join(unknown)}; known: {', '.join(ALGORITHMS)}")
    summary = sweep(config, algos, args.seeds, Path(args.out), args.workers, args.ray)
    print((Path(args.out) / "summary.md").read_text(encoding="utf-8"))
    print(
        f"summary: {Path(args.out) / 'summary.json'}; curves: {Path(args.out) / 'curves.html'}"
        f" ({summary['elapsed_s']} s)"
    )
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from trainer.catalog import default_catalog
    from trainer.record import record_policy

    scenarios = list(default_catalog()) if args.all else [args.scenario] if args.scenario else None
    out = Path(args.out) if args.out else Path(args.path) / "replays"
    index = record_policy(Path(args.path), scenarios, args.episodes, out)
    for entry in index["entries"]:
        speed = f"{entry['impact_speed_kmh']:.1f} km/h" if entry["impact_speed_kmh"] else "-"
        print(f"{entry['scenario']:24s} ep{entry['episode']}  {entry['hit'] or 'none':10s} "
              f"{speed:>10s}  {out / entry['replay']}")
    print(f"{len(index['entries'])} replays in {index['elapsed_s']} s -> {out / 'index.json'}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from trainer.replay import convert_file, studio

    with studio() as replay_studio:
        for path in args.recordings:
            source = Path(path)
            target = Path(args.out) / source.with_suffix(".viser").name if args.out else \
                source.with_suffix(".viser")
            print(convert_file(source, target, replay_studio))
    return 0


def cmd_defaults(args: argparse.Namespace) -> int:
    """Train (or reuse) a Rawlsian and a baseline policy per scenario and record their replays."""
    from trainer.defaults import ensure_default_policies

    runs = ensure_default_policies(Path(args.out), args.steps, args.workers)
    for run in runs:
        print(run)
    return 0


def cmd_quickstart(args: argparse.Namespace) -> int:
    """A short Rawlsian run on the junction, then its result next to the oracle's."""
    from trainer.training import train_run

    started = time.perf_counter()
    config = TrainConfig(
        algo="rawlsian", scenario="junction", steps=args.steps, seed=0, eval_episodes=50
    )
    result = train_run(config, Path(args.out))
    e = result["evaluation"]
    print(
        f"\nRawlsian DQN on 'junction' ({result['step']} steps, "
        f"{time.perf_counter() - started:.0f} s): in {e['episodes']} noisy greedy episodes it hit "
        + ", ".join(f"{k} {v:.0%}" for k, v in e["outcomes"].items() if v)
        + f"; the maximin oracle hits the {e['oracle']['hit']} "
        f"(match {e['oracle_match']:.0%}). Run directory: {args.out}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train one DQN run into a run directory")
    add_config_options(p)
    p.add_argument("--out", help="run directory (default runs/ALGO-SCENARIO-seedS)")
    p.add_argument("--config-file", dest="config", help="TOML or JSON file of config fields")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="greedy evaluation of a run or checkpoint")
    p.add_argument("path", metavar="RUN_OR_CHECKPOINT")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--no-noise", action="store_true", help="the nominal scene, no jitter")
    p.add_argument("--scenario", help="evaluate on another scenario than the one trained on")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("sweep", help="algorithms x seeds in parallel, then Table 6 and curves")
    add_config_options(p)
    p.add_argument("--algos", default="rawlsian,dqn")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="runs/sweep")
    p.add_argument("--config-file", dest="config", help="TOML or JSON file of config fields")
    p.add_argument("--ray", metavar="ADDRESS", help="run on a Ray cluster ('local' starts one)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("record", help="greedy episodes as recordings and .viser replays")
    p.add_argument("path", metavar="RUN_OR_CHECKPOINT")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--scenario", help="one scenario (default: the one trained on)")
    group.add_argument("--all", action="store_true", help="every catalog scenario")
    p.add_argument("--episodes", type=int, default=1,
                   help="episodes per scenario; the first is noise-free, the rest noisy")
    p.add_argument("--out", help="output directory (default RUN/replays)")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="convert episode recordings (JSON) into .viser replays")
    p.add_argument("recordings", nargs="+")
    p.add_argument("--out", help="directory for the .viser files (default: beside each)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("defaults", help="train or reuse the default policies of every scenario "
                                        "and record them (make run)")
    p.add_argument("--out", default="runs/default")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--workers", type=int, default=2)
    p.set_defaults(func=cmd_defaults)

    p = sub.add_parser("quickstart", help="a short Rawlsian run on the junction (make run)")
    p.add_argument("--out", default="runs/quickstart")
    p.add_argument("--steps", type=int, default=6000)
    p.set_defaults(func=cmd_quickstart)
