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


@pytest.mark.parametrize("report_process", ["true", "false"])
def test_only_a_worker_computing_its_own_reports_starts_with_the_statistics_libraries(
        report_process, tmp_path):
    env = {**os.environ, "ENVIRONMENT": "test", "SECRET_KEY": "s" * 32,
           "DATA_DIR": str(tmp_path), "DATABASE_URL": f"sqlite:///{tmp_path / 'survey.db'}",
           "REPORT_PROCESS": report_process}
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, backend.main; backend.main.app_factory(); "
         f"print(','.join(m for m in {REPORT_ONLY!r} if m in sys.modules))"],
        env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == ("" if report_process == "true" else ",".join(REPORT_ONLY))
