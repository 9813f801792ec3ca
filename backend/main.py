"""Uvicorn's entry point: ``backend.main:app_factory`` builds the app from the environment.

With ``--workers N`` uvicorn's master spawns the workers, and each builds its app here. A
worker asks the kernel to SIGTERM it when its master dies: after a SIGKILL of the master no
orphan keeps serving and holding the port, so a restart can bind it again.
"""

import ctypes
import gc
import multiprocessing
import os
import signal
import sys

from fastapi import FastAPI

from backend.app import create_app

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent dies (Linux)."""


def die_with_master() -> None:
    """In a worker uvicorn spawned, be SIGTERMed when the master dies (Linux; elsewhere a
    no-op). A worker whose master is already gone stops at once."""
    master = multiprocessing.parent_process()
    if master is None or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return
    if os.getppid() != master.pid:  # the master died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def app_factory() -> FastAPI:
    """A worker's app. Everything built here lives as long as the worker, so it is exempt
    from the cyclic garbage collector (``gc.freeze``): its full passes over the ~200,000
    objects of the app and its libraries stalled every request in flight, the tail of the
    open-loop bench (p99 at 500 answers/s: 762 ms before, 24 ms after). The interpreter's
    switch interval is the worker's too (``Settings.switch_interval_ms``)."""
    die_with_master()
    app = create_app(migrate=True)
    sys.setswitchinterval(app.state.settings.switch_interval_ms / 1000)
    gc.freeze()
    return app
