"""The ``backend`` command line: serve, migrate, researcher add."""

from __future__ import annotations

import argparse
import getpass
import os
import sys
from collections.abc import Sequence

from backend.settings import ConfigurationError, Settings

DATABASE_WAIT_S = 60.0
"""How long ``serve`` and ``migrate`` wait for the database to accept connections."""


def wait_for_database(engine) -> None:
    import time

    from sqlalchemy import text
    from sqlalchemy.exc import OperationalError

    deadline = time.monotonic() + DATABASE_WAIT_S
    while True:
        try:
            with engine.connect() as connection:
                connection.execute(text("SELECT 1"))
            return
        except OperationalError as exc:
            if time.monotonic() > deadline:
                raise ValueError(f"database: not reachable after {DATABASE_WAIT_S:.0f} s: "
                                 f"{exc.orig}") from exc
            print("waiting for the database...", flush=True)
            time.sleep(1.0)


def cmd_migrate(settings: Settings, args: argparse.Namespace) -> int:
    from backend.db import make_engine
    from backend.migrate import upgrade_to_head

    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.resolved_database_url)
    wait_for_database(engine)
    revision = upgrade_to_head(engine)
    print(f"database at revision {revision}")
    return 0


def cmd_serve(settings: Settings, args: argparse.Namespace) -> int:
    import uvicorn

    from backend.settings import refuse_placeholder_beyond_loopback

    host = args.host or settings.host
    try:
        refuse_placeholder_beyond_loopback(settings.secret_key, host)
    except ConfigurationError as exc:
        print(f"backend: refusing to start: {exc}", file=sys.stderr)
        return 2
    cmd_migrate(settings, args)  # once, before any worker starts; workers then find it at head
    port = args.port or settings.port
    workers = args.workers or settings.workers
    print(f"serving on http://{host}:{port} with {workers} worker(s)", flush=True)
    from backend.logs import LOGGING

    uvicorn.run("backend.main:app_factory", factory=True, host=host, port=port,
                workers=workers, loop=settings.event_loop, log_config=LOGGING, access_log=False,
                proxy_headers=settings.forwarded_allow_ips is not None,
                forwarded_allow_ips=settings.forwarded_allow_ips,
                timeout_keep_alive=settings.timeout_keep_alive_s,
                limit_concurrency=settings.limit_concurrency,
                h11_max_incomplete_event_size=settings.max_incomplete_event_bytes)
    return 0


def _researcher_password() -> str:
    return os.environ.get("RESEARCHER_PASSWORD") or getpass.getpass("password: ")


def cmd_researcher_add(settings: Settings, args: argparse.Namespace) -> int:
    from backend.researchers import add_researcher

    add_researcher(settings, args.email, _researcher_password())
    print(f"researcher {args.email} added")
    return 0


def cmd_researcher_list(settings: Settings, args: argparse.Namespace) -> int:
    from backend.researchers import list_researchers

    for account in list_researchers(settings):
        print(f"{account.email}\tadded {account.created_at:%Y-%m-%d}\t"
              f"{account.sessions} session(s)")
    return 0


def cmd_researcher_remove(settings: Settings, args: argparse.Namespace) -> int:
    from backend.researchers import remove_researcher

    remove_researcher(settings, args.email)
    print(f"researcher {args.email} removed")
    return 0


def cmd_researcher_reset_password(settings: Settings, args: argparse.Namespace) -> int:
    from backend.researchers import reset_password

    ended = reset_password(settings, args.email, _researcher_password())
    print(f"password of {args.email} reset; {ended} session(s) ended")
    return 0


def cmd_researcher_revoke(settings: Settings, args: argparse.Namespace) -> int:
    from backend.researchers import revoke_researcher_sessions

    ended = revoke_researcher_sessions(settings, args.email)
    print(f"{ended} session(s) of {args.email} ended")
    return 0


def cmd_import(settings: Settings, args: argparse.Namespace) -> int:
    from pathlib import Path

    from backend.db import session_factory
    from backend.importer import ImportErrorDetail, import_run
    from backend.migrate import migrated_engine
    from backend.publication import PublicationError, import_publication, is_publication
    from backend.study_catalog import known_scenarios

    engine = migrated_engine(settings)
    sessions = session_factory(engine)
    status = 0
    for run_dir in args.run_dirs:
        if is_publication(Path(run_dir)):
            try:
                published = import_publication(Path(run_dir), settings.data_dir)
            except PublicationError as exc:
                print(f"backend: cannot import {run_dir}: {exc}", file=sys.stderr)
                status = 2
                continue
            generated = f" and {published.generated_scenarios} generated scenarios" \
                if published.generated_scenarios else ""
            print(f"{run_dir}: publication with {published.pictures} pictures, "
                  f"{published.reference_policies} reference policies{generated}")
            continue
        try:  # each run its own transaction: a refused one leaves no row and no file
            with sessions() as session:
                result = import_run(session, Path(run_dir), settings.replays_dir,
                                    known_scenarios(settings.data_dir))
        except (ImportErrorDetail, OSError) as exc:
            print(f"backend: cannot import {run_dir}: {exc}", file=sys.stderr)
            status = 2
            continue
        print(f"{run_dir}: policy {result.policy} "
              f"({'new' if result.created_policy else 'already known'}), "
              f"{result.decisions_added} decisions and {result.replays_added} replays added")
    return status


def cmd_export(settings: Settings, args: argparse.Namespace) -> int:
    from pathlib import Path

    from backend.backup import export_data
    from backend.migrate import migrated_engine

    counts = export_data(migrated_engine(settings), Path(args.file))
    print(f"exported {', '.join(f'{n} {t}' for t, n in counts.items())} to {args.file}")
    return 0


def cmd_restore(settings: Settings, args: argparse.Namespace) -> int:
    from pathlib import Path

    from backend.backup import restore_data
    from backend.migrate import migrated_engine

    counts = restore_data(migrated_engine(settings), Path(args.file))
    print(f"restored {', '.join(f'{n} {t}' for t, n in counts.items())}")
    return 0


def cmd_rollups(settings: Settings, args: argparse.Namespace) -> int:
    from backend.attention import ATTENTION_ID
    from backend.migrate import migrated_engine
    from backend.rollups import rebuild, recount, stored_totals

    engine = migrated_engine(settings)
    if args.rebuild:
        with engine.begin() as connection:
            rows = rebuild(connection, ATTENTION_ID)
        print(f"running totals recounted from the stored answers: {rows} rows")
        return 0
    with engine.connect() as connection:
        truth, _ = recount(connection, ATTENTION_ID)
        stored = stored_totals(connection)
    differing = sorted(k for k in truth.keys() | stored.keys() if truth[k] != stored[k])
    for key in differing[:20]:
        print(f"differs: {key}: stored {stored[key]}, recounted {truth[key]}")
    print(f"{len(truth)} totals checked against a recount of the stored answers: "
          f"{len(differing)} differ" + ("; run `backend rollups --rebuild`" if differing else ""))
    return 1 if differing else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="backend", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("serve", help="migrate, then serve with uvicorn")
    p.add_argument("--host")
    p.add_argument("--port", type=int)
    p.add_argument("--workers", type=int)
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser("migrate", help="migrate the database to the newest revision")
    p.set_defaults(func=cmd_migrate)
    p = sub.add_parser("import", help="register trained runs' policies, decisions and replays, "
                                      "and the trainer's publication (pictures, references)")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR|PUBLICATION")
    p.set_defaults(func=cmd_import)
    p = sub.add_parser("export", help="write the study's data to a JSON-lines file")
    p.add_argument("file")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("restore", help="load an export into an empty database")
    p.add_argument("file")
    p.set_defaults(func=cmd_restore)
    p = sub.add_parser("rollups", help="check the dashboard's running totals against a recount "
                                       "of every stored answer (exit 1 if any differs)")
    p.add_argument("--rebuild", action="store_true", help="replace them with the recount")
    p.set_defaults(func=cmd_rollups)
    p = sub.add_parser("researcher", help="researcher accounts")
    rsub = p.add_subparsers(dest="researcher_command", required=True)
    r = rsub.add_parser("add", help="add a researcher (password from RESEARCHER_PASSWORD or a "
                                    "prompt)")
    r.add_argument("email")
    r.set_defaults(func=cmd_researcher_add)
    r = rsub.add_parser("list", help="list the researchers and their open sessions")
    r.set_defaults(func=cmd_researcher_list)
    r = rsub.add_parser("remove", help="delete a researcher and end their sessions")
    r.add_argument("email")
    r.set_defaults(func=cmd_researcher_remove)
    r = rsub.add_parser("reset-password", help="set a new password (RESEARCHER_PASSWORD or a "
                                               "prompt) and end every session")
    r.add_argument("email")
    r.set_defaults(func=cmd_researcher_reset_password)
    r = rsub.add_parser("revoke", help="end every session of a researcher")
    r.add_argument("email")
    r.set_defaults(func=cmd_researcher_revoke)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = Settings()
    except (ConfigurationError, ValueError) as exc:
        message = str(exc)
        if "SECRET_KEY" in message:
            message = next(line for line in message.splitlines() if "SECRET_KEY" in line)
        print(f"backend: refusing to start: {message.strip()}", file=sys.stderr)
        return 2
    try:
        return int(args.func(settings, args) or 0)
    except ValueError as exc:
        print(f"backend: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
