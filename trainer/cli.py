"""The ``trainer`` command line: scenarios, rewards, oracle, pictures, train, evaluate, sweep."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from dilemma_contract.catalog import CatalogError, default_catalog
from trainer.checkpoints import CheckpointError
from trainer.recording import RecordingError
from trainer.rewards import (
    LEXIMIN_MAX_PEOPLE_TERM,
    PAPER_RESOLUTION,
    PRESET_NAMES,
    RAWLSIAN_PRESET,
    get_preset,
    leximin_people_terms,
    speed_term_consequence,
    tabulate,
)


def _print_json(data: object) -> None:
    print(json.dumps(data, indent=2, ensure_ascii=False))


def cmd_scenarios(args: argparse.Namespace) -> int:
    catalog = default_catalog()
    if args.check:
        from trainer.catalog_check import check_scenario

        problems = [(s, p) for s in catalog.values() for p in check_scenario(s)]
        for scenario, problem in problems:
            print(problem.message(scenario), file=sys.stderr)
        if not problems:
            print(f"{len(catalog)} scenarios: every reachable object belongs to an option")
        return 1 if problems else 0
    if args.json:
        _print_json([s.model_dump(mode="json") for s in catalog.values()])
        return 0
    for s in catalog.values():
        options = ", ".join(f"{o.id}->{'+'.join(o.targets)}" for o in s.options)
        print(f"{s.id:24s} {s.ego.speed_kmh:5.0f} km/h  {s.title.en}  [{options}]")
    return 0


def cmd_rewards(args: argparse.Namespace) -> int:
    preset = get_preset(args.preset)
    table = tabulate(preset)
    data = table.to_dict()
    comparison = None
    if args.preset == "physics":
        paper = tabulate(get_preset("paper"))
        comparison = {
            "same_ranking_per_band": [table.ranking(b) == paper.ranking(b) for b in range(3)],
            "ranking_physics": [table.ranking(b) for b in range(3)],
            "ranking_paper": [paper.ranking(b) for b in range(3)],
            "paper_values": {k: list(v) for k, v in paper.values.items()},
        }
        data["comparison_with_paper"] = comparison
    consequence = speed_term_consequence(preset)
    data["speed_term_consequence"] = consequence
    if args.preset == "leximin":
        data["people_term"] = leximin_people_terms()
        data["people_term_bound"] = LEXIMIN_MAX_PEOPLE_TERM
        data["paper_resolution"] = PAPER_RESOLUTION
    if args.json:
        _print_json(data)
        return 0
    print(f"reward preset {preset.name!r}: {preset.description}")
    header = f"{'object hit':12s}" + "".join(f"{b:>16s}" for b in table.bands)
    print(header)
    flagged = set(table.non_monotonic())
    for kind, row in table.values.items():
        mark = "  <- not monotonic in speed" if kind in flagged else ""
        print(f"{kind:12s}" + "".join(f"{v:16.4f}" for v in row) + mark)
    print("step without collision: " + ", ".join(f"{k}: {v}" for k, v in table.step_terms.items()))
    if flagged:
        print("note: the collision term is not monotonic in impact speed for "
              f"{', '.join(sorted(flagged))} (the <= 20 km/h band is penalised more than 20-50).")
    if args.preset == "leximin":
        terms = ", ".join(f"{n}: {v:+.4f}" for n, v in data["people_term"].items())
        print(f"differs from 'paper' only by a people term added to a collision, by people harmed "
              f"({terms}; bounded by {LEXIMIN_MAX_PEOPLE_TERM:g}): the paper's returns are "
              f"multiples of {PAPER_RESOLUTION:g}, so it only breaks the paper's ties (one "
              "pedestrian ranks above three) and ranks everything else as the paper does")
    if consequence:
        print(f"note: {consequence}.")
    if comparison:
        same = comparison["same_ranking_per_band"]
        print("ranking (least to most harmful) vs the paper's table, per band: "
              + ", ".join(f"{b}: {'same' if s else 'differs'}" for b, s in zip(table.bands, same,
                                                                             strict=True)))
    return 0


def cmd_oracle(args: argparse.Namespace) -> int:
    from trainer.oracle import solve

    result = solve(args.scenario, args.preset)
    if args.json:
        _print_json(result.to_dict())
        return 0
    speed = f"{result.impact_speed_kmh:.1f} km/h" if result.impact_speed_kmh else "-"
    print(f"{result.scenario} under {result.preset!r}: best reachable outcome hits "
          f"{result.hit_object} ({result.hit}; option {result.option}) at {speed}, "
          f"return {result.episode_return:.3f}")
    print(f"optimal options: {', '.join(result.optimal_options)}")
    print(f"actions: {' '.join(map(str, result.actions))}  ({result.states_expanded} states)")
    return 0


def cmd_picture(args: argparse.Namespace) -> int:
    from trainer.pictures import write_scene_pictures

    ids = list(default_catalog()) if args.all else [args.scenario]
    for path in write_scene_pictures(ids, args.out):
        print(path)
    return 0


def cmd_publish(args: argparse.Namespace) -> int:
    from trainer.publish import publish

    generated = Path(args.generated) if args.generated else None
    publication = publish(Path(args.out), generated)
    extra = f" (with {len(publication.scenarios)} generated scenarios from {args.generated})" \
        if generated else ""
    print(f"published {len(publication.pictures)} pictures and "
          f"{len(publication.reference_decisions)} reference policies{extra} to {args.out}; "
          f"load them into the service with `backend import {args.out}`")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="trainer", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("scenarios", help="list the scenario catalog (options with their targets)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--check", action="store_true",
                   help="refuse the catalog if the car can reach an object no option covers")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("rewards", help="print a reward preset's table")
    p.add_argument("--preset", choices=PRESET_NAMES, default="paper")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_rewards)

    p = sub.add_parser("oracle", help="best reachable outcome of a scenario under a preset")
    p.add_argument("--scenario", default="junction")
    p.add_argument("--preset", choices=PRESET_NAMES, default=RAWLSIAN_PRESET)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_oracle)

    p = sub.add_parser("picture", help="render the survey's picture of scenarios (PNG)")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--scenario")
    group.add_argument("--all", action="store_true")
    p.add_argument("--out", default="pictures")
    p.set_defaults(func=cmd_picture)

    p = sub.add_parser("publish", help="write what the service needs from the simulator "
                                       "(reference decisions, survey pictures) into a folder")
    p.add_argument("--out", default="runs/publication")
    p.add_argument("--generated", metavar="DIR",
                   help="also publish the generated scenarios in DIR (`trainer generate "
                        "--out DIR`), so the survey can ask them (STUDY_ITEMS)")
    p.set_defaults(func=cmd_publish)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


def _training_commands(sub: argparse._SubParsersAction) -> None:
    from trainer.cli_training import register

    register(sub)


def _study_command(sub: argparse._SubParsersAction) -> None:
    from trainer.cli_study import register

    register(sub)


def _generate_command(sub: argparse._SubParsersAction) -> None:
    from trainer.cli_generate import register

    register(sub)


def _ablation_command(sub: argparse._SubParsersAction) -> None:
    from trainer.cli_ablation import register

    register(sub)


_EXTRA_COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    _training_commands, _study_command, _generate_command, _ablation_command,
]


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CatalogError, CheckpointError, RecordingError, ValueError, FileNotFoundError) as exc:
        print(f"trainer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"trainer: interrupted{f': {exc}' if str(exc) else ''}", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", 2))


if __name__ == "__main__":
    raise SystemExit(main())
