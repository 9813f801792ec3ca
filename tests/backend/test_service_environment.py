"""The service's tests run where the trainer's dependencies are not installed (``make test``
runs them in a venv of the service alone and says so in ``SERVICE_ONLY``)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import pytest

TRAINER_ONLY = ("torch", "gymnasium", "highway_env", "pygame")


@pytest.mark.skipif(os.environ.get("SERVICE_ONLY") != "1",
                    reason="run by `make test` in the service's own venv")
def test_no_trainer_dependency_is_installed_beside_the_service():
    assert [m for m in TRAINER_ONLY if importlib.util.find_spec(m) is not None] == []


REPORT_ONLY = ("scipy", "statsmodels")
"""The dashboard's statistics libraries: about 2 s of a worker's start-up if it imported them."""


def test_a_worker_starts_without_the_dashboards_statistics_libraries():
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, backend.main; "
         f"print(','.join(m for m in {REPORT_ONLY!r} if m in sys.modules))"],
        capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == ""
