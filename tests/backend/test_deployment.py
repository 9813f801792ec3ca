"""docker-compose.yml and the Dockerfile: valid shape, secrets required, commands that work."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
BACKEND = str(Path(sys.executable).with_name("backend"))


def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_compose_has_database_service_and_trainer_job():
    services = compose()["services"]
    assert set(services) == {"db", "app", "trainer"}
    assert "pg_isready" in " ".join(services["db"]["healthcheck"]["test"])
    assert "db-data" in " ".join(services["db"]["volumes"])
    for name in ("app", "trainer"):
        assert services[name]["depends_on"]["db"]["condition"] == "service_healthy"
    app_command = services["app"]["command"]
    assert app_command[:2] == ["backend", "serve"] and "--workers" in app_command
    assert "trainer defaults" in services["trainer"]["command"][-1]
    assert "backend import" in services["trainer"]["command"][-1]
    assert services["trainer"]["restart"] == "no"


def test_required_secrets_fail_loudly_when_unset():
    text = (ROOT / "docker-compose.yml").read_text()
    assert "${POSTGRES_PASSWORD:?" in text and "${SECRET_KEY:?" in text
    env = compose()["services"]["app"]["environment"]
    assert env["ENVIRONMENT"] == "production"


def test_dockerfile_installs_the_cpu_torch_and_serves():
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "torch==2.13.0" in dockerfile and "/whl/cpu" in dockerfile
    assert 'CMD ["backend", "serve"]' in dockerfile and "USER dilemma" in dockerfile


def test_production_without_a_secret_refuses_to_start(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "SECRET_KEY"}
    env.update(ENVIRONMENT="production", DATA_DIR=str(tmp_path))
    result = subprocess.run([BACKEND, "serve", "--port", "1"], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert "SECRET_KEY" in result.stderr and "refusing to start" in result.stderr
