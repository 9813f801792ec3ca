"""The dashboard's reports are computed in a process beside the worker (backend.report_process):
the same numbers as computed in the worker, none of the worker's CPU, and a child that dies is
replaced without the researcher noticing. On SQLite and PostgreSQL.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import time

import httpx
import pytest
from fastapi.testclient import TestClient

from backend.report_process import encoded_report
from backend.researchers import add_researcher
from dilemma_contract.catalog import default_catalog
from tests.backend.helpers import researcher_of, respond_choosing
from tests.backend.live import serve_with_runs
from tests.backend.test_event_loop import load_study

pytestmark = pytest.mark.serial  # it measures the CPU a worker spends on a report

EMAIL, PASSWORD = "reports@study.example", "reports-in-a-child"
REPORTS = {  # route -> (report, its parameters)
    "/api/agreement": ("agreement", {"grain": "option"}),
    "/api/agreement?grain=kind&require_attention=false": (
        "agreement", {"grain": "kind", "require_attention": False}),
    "/api/agreement?min_answer_ms=1000": ("agreement", {"grain": "option",
                                                        "min_answer_ms": 1000}),
    "/api/agreement/groups": ("groups", {"grain": "option"}),
    "/api/agreement/activity": ("activity", {}),
    "/api/agreement/training": ("training", {}),
}
SCAN_RESPONDENTS = 6_000
"""Enough for a report that scans every answer to take a good part of ``MEASURED_S``."""
MEASURED_S = 0.5
"""How long reports are asked for, one after the other, while the worker's CPU is measured."""
EXIT_WITHIN_S = 10
"""How soon a report process must be gone once its worker is."""
WORKER_SHARE = 0.25
"""The most of a report's wall time the worker itself may spend on CPU."""


@pytest.fixture
def researcher(app, settings, recorded_runs) -> TestClient:
    return researcher_of(app, settings, recorded_runs, EMAIL, PASSWORD)


def report_in_worker(app, settings, name: str, params: dict) -> dict:
    """What the worker itself computes for the report (``REPORT_PROCESS=false``)."""
    from backend.dashboard_schemas import Exclusions

    grain = params.get("grain")
    ex = Exclusions(**{k: v for k, v in params.items() if k != "grain"})
    arguments = {} if grain is None else {"ex": ex, "grain": grain}
    with app.state.sessions() as session:
        return json.loads(encoded_report(session, settings, name, arguments))


def test_every_report_from_the_child_equals_the_worker_s_own(app, settings, researcher):
    catalog = default_catalog()
    for n in range(4):  # each picks the n-th option where there is one: the counts differ
        respond_choosing(app, lambda sid, n=n: catalog[sid].options[n % len(
            catalog[sid].options)].id, "female" if n % 2 else "male", attention_ok=n != 3,
            answer_ms=400 + 500 * n)
    for path, (name, params) in REPORTS.items():
        response = researcher.get(path)
        assert response.status_code == 200, (path, response.text)
        assert response.headers["content-type"] == "application/json"
        assert response.json() == report_in_worker(app, settings, name, params), path
    children = multiprocessing.active_children()
    assert children, "no report process was started"
    for child in children:  # it yields the cores to the worker serving the survey
        assert (os.getpriority(os.PRIO_PROCESS, child.pid)
                == os.getpriority(os.PRIO_PROCESS, 0) + settings.report_niceness)


def test_a_report_costs_the_worker_almost_no_cpu(app, settings, researcher):
    load_study(app.state.engine, SCAN_RESPONDENTS, first=0)
    path = "/api/agreement?min_answer_ms=1"  # scans every answer: the slowest report there is
    assert researcher.get(path).status_code == 200  # the child started, the pages warm
    wall, cpu, reports = time.perf_counter(), time.process_time(), 0
    while time.perf_counter() - wall < MEASURED_S:  # on a fast machine, a few reports
        assert researcher.get(path).status_code == 200
        reports += 1
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    assert cpu <= WORKER_SHARE * wall, (f"the worker spent {cpu:.3f} s of CPU on {reports} "
                                        f"reports that took {wall:.3f} s")


def descendants(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    children = [int(p) for p in found.split()]
    return children + [d for child in children for d in descendants(child)]


def running(pid: int) -> bool:
    """Neither gone nor a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def report_processes() -> list[int]:
    return sorted(p.pid for p in multiprocessing.active_children())


def test_the_report_process_outlives_the_request_that_started_it(researcher):
    """A request's thread starts the child (here each request has a thread of its own); the
    child must not die with that thread, or every report would wait for a new one."""
    for child in multiprocessing.active_children():  # so that this test's request starts one
        os.kill(child.pid, signal.SIGKILL)
        child.join(timeout=10)
    assert researcher.get("/api/agreement/activity").status_code == 200
    started = report_processes()
    time.sleep(0.5)
    assert researcher.get("/api/agreement/activity").status_code == 200
    assert report_processes() == started and len(started) == 1


def test_the_report_process_exits_with_its_worker(settings):
    add_researcher(settings, EMAIL, PASSWORD)
    server = serve_with_runs(settings, []).start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            assert client.post("/api/auth/login", json={"email": EMAIL, "password": PASSWORD}
                               ).status_code == 200
            assert client.get("/api/agreement/activity").status_code == 200
        children = descendants(server.process.pid)
        assert children, "the worker started no report process"
        os.kill(server.process.pid, signal.SIGKILL)  # the worker (one: uvicorn runs it alone)
        server.process.wait()
        deadline = time.monotonic() + EXIT_WITHIN_S
        while any(running(pid) for pid in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in children if running(pid)], \
            "a report process outlived its worker"
    finally:
        server.kill()


def test_a_killed_report_process_is_replaced(app, settings, researcher):
    respond_choosing(app, lambda _s: None)
    first = researcher.get("/api/agreement")
    assert first.status_code == 200
    children = multiprocessing.active_children()
    assert children, "no report process to kill"
    for child in children:
        os.kill(child.pid, signal.SIGKILL)
        child.join(timeout=10)
    again = researcher.get("/api/agreement")
    assert again.status_code == 200, again.text
    assert again.json() == first.json()
