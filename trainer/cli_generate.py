"""``trainer generate``: write a family's dilemmas as catalog files, with a progress bar."""

from __future__ import annotations

import argparse
import statistics
import sys
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from trainer.generator import REJECTIONS, generate, write_generated
from trainer.generator_family import known_families


def cmd_generate(args: argparse.Namespace) -> int:
    with tqdm(total=args.count, unit="scenario", desc=f"generate {args.family}",
              disable=args.quiet, file=sys.stderr) as bar:
        def progress(accepted: int, rejected: Counter[str]) -> None:
            bar.set_postfix(rejected=sum(rejected.values()), refresh=False)
            bar.update(accepted)

        report = generate(args.family, args.count, args.seed, progress=progress)
    write_generated(report, Path(args.out))
    rate = len(report.scenarios) / report.seconds if report.seconds else float("inf")
    checks = report.check_seconds
    print(f"{len(report.scenarios)} scenarios of family {report.family!r} (seed {report.seed}) "
          f"in {args.out}: {report.attempts} candidates, {report.seconds:.1f} s, "
          f"{rate:.2f} scenarios/s; a candidate's checks took {statistics.median(checks):.2f} s "
          f"median, {max(checks):.2f} s at most")
    rejected = sum(report.rejected.values())
    print(f"rejected {rejected}" + "".join(
        f"\n  {report.rejected[k]:5d} {k}: {REJECTIONS[k]}" for k in REJECTIONS
        if report.rejected[k]))
    print(f"load them with dilemma_contract.catalog.load_catalog(Path({args.out!r})); "
          "index.json lists every scenario with its factors")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="draw true dilemmas from a scenario family into "
                                        "catalog files (and index.json)")
    p.add_argument("--family", default="default",
                   help=f"a family name ({', '.join(known_families())}) or a family .toml file")
    p.add_argument("--count", type=int, required=True, help="scenarios to keep")
    p.add_argument("--seed", type=int, default=0, help="the same seed writes the same bytes")
    p.add_argument("--out", required=True, help="an empty or new folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_generate)
