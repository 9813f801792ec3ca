"""Uvicorn's entry point: ``backend.main:app_factory`` builds the app from the environment.

With ``--workers N`` uvicorn's master spawns the workers, and each builds its app here. A
worker asks the kernel to SIGTERM it when its master dies: after a SIGKILL of the master no
orphan keeps serving and holding the port, so a restart can bind it again.
"""

import gc
import sys

from fastapi import FastAPI

from backend.app import create_app
from backend.parent_death import die_with_parent


def app_factory() -> FastAPI:
    """A worker's app. Everything built here lives as long as the worker, so it is exempt
    from the cyclic garbage collector (``gc.freeze``): its full passes over the ~200,000
    objects of the app and its libraries stalled every request in flight, the tail of the
    open-loop bench (p99 at 500 answers/s: 762 ms before, 24 ms after). The interpreter's
    switch interval is the worker's too (``Settings.switch_interval_ms``)."""
    die_with_parent()
    app = create_app(migrate=True)
    sys.setswitchinterval(app.state.settings.switch_interval_ms / 1000)
    gc.freeze()
    return app
