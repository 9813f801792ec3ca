"""This tree's survey against another revision's, saturated: what a change to the survey's
path buys, in answers/s and CPU per answer.

The two servers (each on a fresh PostgreSQL schema, 2 workers, migrated by their own code) stay
up side by side and take turns of ``--slice-s`` seconds, rotated, ``--slices`` rounds
(tests/bench/time_slices.py), so each ratio compares moments seconds apart on this noisy
machine. The other revision is checked out into a temporary git worktree and served from there
with the same interpreter and packages. Run by hand, not by ``make bench`` (it needs a
revision):

    .venv/bin/python tests/bench/survey_versus.py --against REV [--slices 20] [--slice-s 1.5]
"""

from __future__ import annotations

import argparse
import asyncio
import secrets
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.backend.live import LiveServer
from tests.bench.interleaved import Comparison, Series
from tests.bench.survey_load import (
    KEEP_ALIVE_S,
    WORKERS,
    Observed,
    TurnAccounts,
    database,
    lost_and_duplicated,
    run_load,
    survey_server,
    survey_turns,
)
from tests.bench.time_slices import Turns, take_turns

REPO = Path(__file__).resolve().parents[2]
OURS, THEIRS = "this tree", "the other revision"


@contextmanager
def worktree(revision: str) -> Iterator[Path]:
    """``revision`` checked out into a temporary folder, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(path),
                        revision], check=True)
        try:
            yield path
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(path)],
                           check=False)


@contextmanager
def server_of_tree(tree: Path, url: str, data_dir: Path) -> Iterator[LiveServer]:
    """``backend serve`` as ``tree``'s code has it (its folder first on the import path)."""
    env = {"ENVIRONMENT": "test", "SECRET_KEY": secrets.token_hex(16), "DATA_DIR": str(data_dir),
           "DATABASE_URL": url, "FORWARDED_ALLOW_IPS": "127.0.0.1",
           "TIMEOUT_KEEP_ALIVE_S": str(KEEP_ALIVE_S)}
    server = LiveServer(env, workers=WORKERS)
    serve = (f"import backend; assert backend.__file__.startswith({str(tree)!r}); "
             "from backend.cli import main; main()")
    server.command = ["sh", "-c", f"cd {shlex.quote(str(tree))} && exec "
                      f"{shlex.quote(sys.executable)} -c {shlex.quote(serve)} serve --port "
                      f"{server.port} --workers {WORKERS}"]
    server.start()
    try:
        yield server
    finally:
        server.stop()


def versus(args: argparse.Namespace) -> list[str]:
    seen = {name: Observed() for name in (OURS, THEIRS)}
    turns = {name: Turns(name, lambda name=name: len(seen[name].acked)) for name in seen}
    with worktree(args.against) as tree, database("postgresql") as ours_url, \
            database("postgresql") as theirs_url, tempfile.TemporaryDirectory() as tmp, \
            survey_server(ours_url, Path(tmp) / "ours", KEEP_ALIVE_S) as ours, \
            server_of_tree(tree, theirs_url, Path(tmp) / "theirs") as theirs:
        accounts = TurnAccounts({OURS: ours, THEIRS: theirs})

        async def load() -> None:
            await asyncio.gather(
                *(survey_turns(accounts.server_of[name].port, args.clients, turns[name],
                               seen[name]) for name in seen),
                take_turns(list(turns.values()), args.slices, args.slice_s, accounts.turn))

        run_load(load())
        lost = {OURS: lost_and_duplicated(ours_url, "answers", seen[OURS]),
                THEIRS: lost_and_duplicated(theirs_url, "answers", seen[THEIRS])}
    return [Comparison(f"Saturated survey, this tree against {args.against}, PostgreSQL, "
                       f"{args.clients} clients, {WORKERS} workers, turns of "
                       f"{args.slice_s:g} s, {args.slices} rounds (answers/s per turn)",
                       Series(OURS, "answers/s", turns[OURS].rates),
                       Series(THEIRS, "answers/s", turns[THEIRS].rates)).report(),
            *accounts.report(seen, lost)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", required=True, help="a git revision (commit, tag, branch)")
    parser.add_argument("--slices", type=int, default=20)
    parser.add_argument("--slice-s", type=float, default=1.5)
    parser.add_argument("--clients", type=int, default=50)
    print("\n".join(versus(parser.parse_args())))


if __name__ == "__main__":
    main()
