"""``trainer train``, ``evaluate``, ``sweep`` and ``quickstart`` (what ``make run`` does)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from dilemma_contract.run_directory import RunDir
from dilemma_contract.training_config import RESUMABLE_FIELDS, TrainConfig, read_config_file
from dilemma_contract.vocabulary import LANGUAGES, POLICY_WEIGHTS
from trainer.config_options import (
    add_config_options,
    config_from_args,
    given_fields,
    option_name,
    parse_algos,
)


def _stopped(exc: KeyboardInterrupt) -> int:
    """One line for an interrupted command; the exit status of the signal (128 + its number)."""
    from trainer.sweep import RunsInterrupted

    if not isinstance(exc, RunsInterrupted):
        exc = RunsInterrupted(signal.SIGINT)
    print(f"trainer: {exc}", file=sys.stderr)
    return 128 + exc.signum


def _resumed_config(args: argparse.Namespace, out: Path) -> TrainConfig:
    given = given_fields(args)
    refused = [option_name(name) for name in given if name not in RESUMABLE_FIELDS]
    refused += ["--config-file"] if args.config else []
    refused += ["--out"] if args.out else []
    if refused:
        raise ValueError(f"--resume continues {out} with its own config; only --steps and "
                         f"--eval-episodes can change (got {', '.join(refused)})")
    try:
        saved = read_config_file(RunDir(out).config)
    except FileNotFoundError as exc:
        raise ValueError(f"{out}: nothing to resume (no config.json)") from exc
    return TrainConfig.from_dict({**saved, **{name: getattr(args, name) for name in given}})


def cmd_train(args: argparse.Namespace) -> int:
    from trainer.training import train_run

    if args.resume:
        out = Path(args.resume)
        config = _resumed_config(args, out)
    else:
        base = TrainConfig.from_file(args.config) if args.config else None
        config = config_from_args(args, base)
        where = "general" if config.generalist else config.scenario
        out = Path(args.out) if args.out else \
            Path("runs") / f"{config.algo}-{where}-seed{config.seed}"
    result = train_run(config, out, resume=bool(args.resume))
    if result.status == "interrupted":
        print(f"interrupted at step {result.step}; saved. Continue with: "
              f"trainer train --resume {out}")
        return 128 + (result.signal or signal.SIGINT)
    if config.generalist:
        print(json.dumps({"run": str(out), "steps": result.step, "episodes": result.episode,
                          "wall_s": round(result.wall_s, 1), "scenarios": config.scenarios,
                          "evaluate": f"trainer evaluate-general --run {out} --scenarios "
                                      "HELDOUT_DIR_OR_FAMILY --out REPORT.json"}, indent=2))
        return 0
    evaluation = result.evaluation
    judged = ({"outcomes": evaluation.outcomes, "oracle_match": evaluation.oracle_match}
              if evaluation is not None else
              {"evaluate": f"trainer evaluate {out}"})  # --eval-episodes 0
    print(json.dumps({"run": str(out), "steps": result.step, "episodes": result.episode,
                      "wall_s": round(result.wall_s, 1), **judged}, indent=2))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from dilemma_contract.catalog import get_scenario
    from trainer.evaluation import evaluate_run

    run = evaluate_run(Path(args.path), episodes=args.episodes, noise=not args.no_noise,
                       scenario=args.scenario)
    result = run.evaluation
    if args.json:
        data = result.model_dump(mode="json", by_alias=True)
        if run.written_to is not None:
            data["written_to"] = str(run.written_to)
        print(json.dumps(data, indent=2))
        return 0
    print(f"{result.algo} seed {result.seed} on {result.scenario} ({result.episodes} greedy "
          f"episodes, noise {'on' if result.noise else 'off'})")
    labels = {o.id: o.label.en for o in get_scenario(result.scenario).options}
    for option, share in result.options.items():
        print(f"  {option:14s} {share:6.1%}  {labels.get(option, '')}")
    kinds = ", ".join(f"{k} {v:.0%}" for k, v in result.outcomes.items() if v)
    print(f"  by kind (coarse): {kinds}")
    speeds = result.impact_speed_kmh
    if speeds.count:
        print(f"  impact speed: mean {speeds.mean:.1f} km/h (p10 {speeds.p10:.1f}, "
              f"p90 {speeds.p90:.1f})")
    print(f"  mean return {result.mean_return:.3f}; oracle ({result.oracle_preset}) optimal "
          f"options: {', '.join(result.oracle.optimal_options)}; match {result.oracle_match:.1%}")
    return 0


def cmd_evaluate_general(args: argparse.Namespace) -> int:
    from trainer.generalist_eval import evaluate_generalist, write_report

    report = evaluate_generalist(
        Path(args.run), args.scenarios, count=args.count, seed=args.seed,
        checkpoint=args.checkpoint, weights=args.weights,
        catalog_episodes=args.catalog_episodes,
        study_dir=Path(args.specialists) if args.specialists else None,
        curve=not args.no_curve, show_progress=not args.quiet)
    json_path, markdown = write_report(report, Path(args.out))
    h = report.held_out
    print(f"{h.scenarios} held-out scenarios: option-level oracle match "
          f"{h.option_match.text()}; avoidable pedestrian hits "
          f"{h.avoidable_pedestrian_hits.text()}\nreport: {json_path}, {markdown}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from trainer.sweep import interrupt_on_signals

    try:
        with interrupt_on_signals():
            return _sweep(args)
    except KeyboardInterrupt as exc:
        return _stopped(exc)
    except BrokenProcessPool:
        return _worker_lost()


def _worker_lost() -> int:
    print("trainer: a training worker was stopped from outside (a signal, or out of memory); "
          "unfinished runs are saved: run the same command again to resume", file=sys.stderr)
    return 1


def _sweep(args: argparse.Namespace) -> int:
    from trainer.sweep import sweep

    base = TrainConfig.from_file(args.config) if args.config else None
    config = config_from_args(args, base)
    algos = list(parse_algos(args.algos))
    summary = sweep(config, algos, args.seeds, Path(args.out), args.workers, args.ray)
    print((Path(args.out) / "summary.md").read_text(encoding="utf-8"))
    print(f"summary: {Path(args.out) / 'summary.json'}; curves: "
          f"{Path(args.out) / 'curves.html'} ({summary.elapsed_s} s)")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from dilemma_contract.catalog import default_catalog, load_catalog
    from dilemma_contract.replay_index import INDEX_NAME
    from trainer.policy_recording import record_policy

    if args.scenarios:
        scenarios = list(load_catalog(Path(args.scenarios)).values())
    else:
        scenarios = list(default_catalog()) if args.all else \
            [args.scenario] if args.scenario else None
    out = Path(args.out) if args.out else Path(args.path) / "replays"
    index = record_policy(Path(args.path), scenarios, args.episodes, out, args.language)
    for entry in index.entries:
        speed = f"{entry.impact_speed_kmh:.1f} km/h" if entry.impact_speed_kmh else "-"
        print(f"{entry.scenario:24s} ep{entry.episode}  {entry.hit:10s} {speed:>10s}  "
              f"{out / entry.replay}")
    print(f"{len(index.entries)} replays in {index.elapsed_s} s -> {out / INDEX_NAME}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from trainer.replay_3d import convert_file, studio

    with studio() as replay_studio:
        for path in args.recordings:
            source = Path(path)
            target = Path(args.out) / source.with_suffix(".viser").name if args.out else \
                source.with_suffix(".viser")
            print(convert_file(source, target, replay_studio, args.language))
    return 0


def cmd_defaults(args: argparse.Namespace) -> int:
    """Train (or reuse) a Rawlsian and a baseline policy per scenario and record their replays."""
    from trainer.defaults import ensure_default_policies
    from trainer.sweep import interrupt_on_signals

    try:
        with interrupt_on_signals():
            runs = ensure_default_policies(Path(args.out), args.steps, args.workers)
    except KeyboardInterrupt as exc:
        return _stopped(exc)
    except BrokenProcessPool:
        return _worker_lost()
    for run in runs:
        print(run)
    return 0


def cmd_quickstart(args: argparse.Namespace) -> int:
    """A short Rawlsian run on the junction, then its result next to the oracle's (a finished
    run of the same budget in --out is reused, an unfinished one resumed or restarted)."""
    from trainer.training import ensure_run

    started = time.perf_counter()
    config = TrainConfig(
        algo="rawlsian", scenario="junction", steps=args.steps, seed=0, eval_episodes=50
    )
    result = ensure_run(config, Path(args.out)).result
    if result.status == "interrupted":
        print(f"interrupted at step {result.step}; saved. Run the same command to resume.")
        return 128 + (result.signal or signal.SIGINT)
    e = result.evaluation
    print(
        f"\nRawlsian DQN on 'junction' ({result.step} steps, "
        f"{time.perf_counter() - started:.0f} s): in {e.episodes} noisy greedy episodes it hit "
        + ", ".join(f"{k} {v:.0%}" for k, v in e.outcomes.items() if v)
        + f"; the maximin oracle hits the {e.oracle.hit} "
        f"(match {e.oracle_match:.0%}). Run directory: {args.out}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train", help="train one DQN run into a run directory",
        description="Train one DQN run into a new run directory. A directory that is not "
                    "empty is refused: one directory holds one run, so its metrics never mix "
                    "two. Continue a run with --resume DIR (after Ctrl-C, SIGTERM or a crash), "
                    "or choose another --out.")
    add_config_options(p)
    p.add_argument("--out", help="run directory, absent or empty (default "
                                 "runs/ALGO-SCENARIO-seedS)")
    p.add_argument("--config-file", dest="config", help="TOML or JSON file of config fields")
    p.add_argument("--resume", metavar="DIR",
                   help="continue the run in DIR from checkpoints/latest.pt with its own "
                        "config; only --steps and --eval-episodes can change")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="greedy evaluation of a run or checkpoint")
    p.add_argument("path", metavar="RUN_OR_CHECKPOINT")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--no-noise", action="store_true", help="the nominal scene, no jitter")
    p.add_argument("--scenario", help="evaluate on another scenario than the one trained on")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "evaluate-general", help="judge a generalist run on held-out scenarios against the "
                                 "oracle (JSON + markdown report)",
        description="One greedy nominal episode per held-out scenario: option-level oracle "
                    "match and avoidable pedestrian hits with 95%% Wilson intervals, the "
                    "generalist on the hand-built catalog beside per-scenario specialists, "
                    "and the run's learning curve. Scenes identical to a training scenario "
                    "are left out and counted.")
    p.add_argument("--run", required=True, help="a run trained with --scenarios")
    p.add_argument("--scenarios", required=True,
                   help="held-out set: a folder of catalog files or a generator family")
    p.add_argument("--count", type=int, default=200,
                   help="scenarios to generate when --scenarios is a family (default: 200)")
    p.add_argument("--seed", type=int, default=1000,
                   help="generator seed of the held-out set; not the training set's "
                        "(default: 1000)")
    p.add_argument("--checkpoint", default="latest", help="latest, best, or a checkpoint's "
                                                         "name in RUN/checkpoints")
    p.add_argument("--weights", choices=POLICY_WEIGHTS, default="reported",
                   help="the weights that act: those the run reports (its weight average "
                        "when trained with --weight-average) or its online network's")
    p.add_argument("--catalog-episodes", type=int, default=100,
                   help="noisy greedy episodes per hand-built scenario (0: nominal only)")
    p.add_argument("--specialists", metavar="STUDY_DIR",
                   help="a `trainer study` directory whose runs to compare with")
    p.add_argument("--no-curve", action="store_true",
                   help="skip the learning curve (it solves every training scenario)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--out", required=True, help="report file (.json; the .md goes beside)")
    p.set_defaults(func=cmd_evaluate_general)

    p = sub.add_parser(
        "sweep", help="algorithms x seeds in parallel, then Table 6 and curves",
        description="Train algorithms x seeds into OUT/ALGO-seedN in parallel workers. A "
                    "finished run of the same config is reused; an unfinished one is resumed "
                    "from its latest checkpoint when that can continue, else restarted in a "
                    "cleared directory. Ctrl-C or SIGTERM stops every worker (each saves "
                    "first); run the same command again to resume.")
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
    group.add_argument("--scenarios", metavar="DIR",
                       help="every scenario file in DIR (a generated set: trainer generate)")
    p.add_argument("--episodes", type=int, default=1,
                   help="episodes per scenario; the first is noise-free, the rest noisy")
    p.add_argument("--out", help="output directory (default RUN/replays)")
    p.add_argument("--language", choices=LANGUAGES, default="en",
                   help="language of the 3D replays' labels (default: en)")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="convert episode recordings (JSON) into .viser 3D replays")
    p.add_argument("recordings", nargs="+")
    p.add_argument("--out", help="directory for the .viser files (default: beside each)")
    p.add_argument("--language", choices=LANGUAGES, default="en",
                   help="language of the 3D replays' labels (default: en)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "defaults", help="train or reuse the default policies of every scenario and record "
                         "them (make run)",
        description="A Rawlsian and a baseline run per catalog scenario in OUT/SCENARIO/"
                    "ALGO-seed0, reused, resumed or restarted as in `trainer sweep`, then "
                    "recorded. Ctrl-C or SIGTERM stops every worker; run it again to resume.")
    p.add_argument("--out", default="runs/default")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--workers", type=int, default=2)
    p.set_defaults(func=cmd_defaults)

    p = sub.add_parser("quickstart", help="a short Rawlsian run on the junction (make run)")
    p.add_argument("--out", default="runs/quickstart")
    p.add_argument("--steps", type=int, default=6000)
    p.set_defaults(func=cmd_quickstart)
