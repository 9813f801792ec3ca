"""A process started by another (a uvicorn worker, a worker's report process) stops when that
one dies, so that no orphan keeps serving, holding the port or computing for nobody."""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent dies (Linux)."""


def die_with_parent() -> None:
    """In a process multiprocessing started, be SIGTERMed when its parent dies (Linux;
    elsewhere a no-op). A process whose parent is already gone stops at once."""
    parent = multiprocessing.parent_process()
    if parent is None or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return
    if os.getppid() != parent.pid:  # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def exit_with_parent() -> None:
    """In a process multiprocessing started from any thread, exit when the parent process
    exits. ``die_with_parent``'s signal follows the *thread* that started the process: a child
    started from a worker's event loop or thread pool would die with that thread. This one
    waits on the parent's sentinel instead, on a thread of its own."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def exit_once_parent_has() -> None:
        parent.join()
        os._exit(0)  # nothing to flush: the process only computed answers for its parent

    threading.Thread(target=exit_once_parent_has, name="exit-with-parent", daemon=True).start()
