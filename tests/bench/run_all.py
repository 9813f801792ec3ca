"""``make bench``: every bench in this folder, one after another, their output written to
``docs/bench-results.md`` (the file the README links), headed by when and on what machine they
ran. The figures to quote are the ratios each bench measures in one run; nothing is copied by
hand. Naming benches (``make bench NAMES="train_speed"``) reruns those alone and replaces their
sections in an existing results file, each section saying when it ran.

    .venv/bin/python tests/bench/run_all.py [--out docs/bench-results.md] [NAME ...]
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import re
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from dilemma_contract.files import write_text

BENCH_DIR = Path(__file__).resolve().parent
NOT_BENCHES = {"run_all.py", "interleaved.py", "bare_insert.py", "__init__.py", "time_slices.py",
               "process_cpu.py", "study_policies.py", "survey_versus.py"}
"""Helpers of the benches, and `survey_versus.py`, run by hand (it needs a revision)."""


def benches(names: list[str]) -> list[Path]:
    every = sorted(p for p in BENCH_DIR.glob("*.py") if p.name not in NOT_BENCHES)
    return [p for p in every if not names or p.stem in names]


SECTION = re.compile(r"^## `(?P<name>[\w.]+)`", re.MULTILINE)


UNDATED = re.compile(r"^(## `[\w.]+` \(\d+ s)\)", re.MULTILINE)
FILE_DATE = re.compile(r"Written by `make bench` on (\d{4}-\d\d-\d\d \d\d:\d\d UTC)")
"""A results file from before sections were dated: its one date goes into each heading."""


def existing_sections(path: Path) -> dict[str, str]:
    """The sections of a results file by bench file name (none when there is no file)."""
    if not path.exists():
        return {}
    text = path.read_text()
    if dated := FILE_DATE.search(text):
        text = UNDATED.sub(rf"\1, {dated[1]})", text)
    starts = [m.start() for m in SECTION.finditer(text)] + [len(text)]
    return {SECTION.match(text, a)["name"]: text[a:b].rstrip() + "\n"
            for a, b in itertools.pairwise(starts)}


CPU_CHECK_LOOP = 300_000
"""Iterations of the fixed loop that says how fast the machine was around a bench."""


def cpu_check_ms(repeats: int = 5) -> float:
    """Median milliseconds of a fixed pure-Python loop. This machine's speed changes between
    runs (the raw env's steps/s: 8,160 one session, 20,466 the next; the survey's saturated
    answers/s: 1,823 and 843 in benches 40 minutes apart); the check beside each section says
    what kind of moment its figures are from when ratios from different runs disagree. It sees
    the CPU only: a slow disk shows in the bare insert's figures instead."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        sum(i * i for i in range(CPU_CHECK_LOOP))
        times.append((time.perf_counter() - started) * 1000)
    return sorted(times)[repeats // 2]


def header() -> str:
    return ("# Benchmark results\n\nWritten by `make bench` (each section says when it ran); "
            f"{platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}. Each bench measures ours against its reference in "
            "the same run; quote the ratios.\n")


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=Path("docs/bench-results.md"))
    parser.add_argument("names", nargs="*", help="bench file names without .py (default: all)")
    args = parser.parse_args()
    sections = existing_sections(args.out) if args.names else {}
    failed = 0
    for bench in benches(args.names):
        print(f"== {bench.name}", flush=True)
        before = cpu_check_ms()
        started = time.monotonic()
        result = subprocess.run([sys.executable, str(bench)], capture_output=True, text=True)
        elapsed = time.monotonic() - started
        after = cpu_check_ms()
        print(result.stdout[-4000:], result.stderr[-2000:] if result.returncode else "")
        failed += result.returncode != 0
        output = result.stdout.strip()
        markdown = output.startswith("#")
        sections[bench.name] = (f"## `{bench.name}` ({elapsed:.0f} s, "
                                f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC"
                                f"{', FAILED' if result.returncode else ''})\n\n"
                                f"CPU check (a fixed loop, lower is faster): {before:.0f} ms "
                                f"before, {after:.0f} ms after.\n\n"
                                + (output if markdown else f"```text\n{output}\n```") + "\n")
    write_text(args.out, "\n".join([header(), *(sections[k] for k in sorted(sections))]))
    print(f"wrote {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
