"""CPU seconds used by the parties of a load run on this machine — the server under test, the
database, the load generator — read from /proc (Linux), so a bench can say where an answer's
CPU went, not only how many answers a second came out.

On 2 shared cores the parties take CPU from each other: a heavier load generator leaves the
server less, so its share is shown beside the server's and the database's.
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass
from pathlib import Path

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PARTIES = ("server", "PostgreSQL", "load generator")


@dataclass(frozen=True)
class CpuSnapshot:
    """Cumulative CPU seconds (user + system) per party at one moment."""

    seconds: dict[str, float]

    def minus(self, earlier: CpuSnapshot) -> dict[str, float]:
        return {party: self.seconds[party] - earlier.seconds[party] for party in PARTIES}


def _stat_fields(pid: str) -> tuple[str, list[str]] | None:
    """(command name, the fields after it) of one process; None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:].split()


def snapshot(server_session: int) -> CpuSnapshot:
    """The server is every process of session ``server_session`` (its workers too; the bench
    starts it in a session of its own); PostgreSQL is every ``postgres`` process (its backends,
    WAL writer, checkpointer: the database's whole cost); the load generator is this process."""
    server = database = 0.0
    for pid in filter(str.isdigit, os.listdir("/proc")):
        found = _stat_fields(pid)
        if found is None:
            continue
        name, fields = found
        used = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime, stime
        if int(fields[3]) == server_session:  # session id
            server += used
        elif name.startswith("postgres"):
            database += used
    own = resource.getrusage(resource.RUSAGE_SELF)
    return CpuSnapshot({"server": server, "PostgreSQL": database,
                        "load generator": own.ru_utime + own.ru_stime})
