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


def _stages() -> dict[str, str]:
    """The Dockerfile's build stages by name: ``FROM ... AS name`` up to the next ``FROM``."""
    stages, name = {}, None
    for line in (ROOT / "Dockerfile").read_text().splitlines():
        if line.startswith("FROM "):
            name = line.split(" AS ")[-1].strip()
            stages[name] = ""
        if name:
            stages[name] += line + "\n"
    return stages


def test_the_service_image_holds_no_trainer_and_defaults_to_production():
    service = _stages()["service"]
    assert "torch" not in service and "COPY trainer" not in service
    assert "'.[service]'" in service and "ENVIRONMENT=production" in service
    assert 'CMD ["backend", "serve"]' in service and "USER dilemma" in service
    targets = {name: s["build"]["target"] for name, s in compose()["services"].items()
               if "build" in s}
    assert targets == {"app": "service", "trainer": "trainer"}


def test_the_trainer_image_installs_the_cpu_torch():
    trainer = _stages()["trainer"]
    assert trainer.startswith("FROM service AS trainer")
    assert "torch==2.13.0" in trainer and "/whl/cpu" in trainer and "USER dilemma" in trainer


def test_production_without_a_secret_refuses_to_start(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "SECRET_KEY"}
    env.update(ENVIRONMENT="production", DATA_DIR=str(tmp_path))
    result = subprocess.run([BACKEND, "serve", "--port", "1"], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert "SECRET_KEY" in result.stderr and "refusing to start" in result.stderr


def _development_env(tmp_path, **extra) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("SECRET_KEY", "HOST")}
    return {**env, "ENVIRONMENT": "development", "DATA_DIR": str(tmp_path), **extra}


def test_the_development_secret_refuses_to_listen_beyond_loopback(tmp_path):
    for args, extra in ((["--host", "0.0.0.0"], {}), ([], {"HOST": "0.0.0.0"}),
                        (["--host", "::"], {})):
        result = subprocess.run([BACKEND, "serve", "--port", "1", *args],
                                env=_development_env(tmp_path, **extra), capture_output=True,
                                text=True, timeout=60)
        assert result.returncode == 2, (args, extra, result.stderr)
        assert "refusing to start" in result.stderr and "SECRET_KEY" in result.stderr
        assert "beyond loopback" in result.stderr and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "dilemma.db").exists(), "refused before migrating"


def test_the_development_secret_is_fine_on_loopback():
    from backend.settings import DEVELOPMENT_SECRET, Settings, is_loopback

    assert all(map(is_loopback, ("127.0.0.1", "127.0.0.2", "::1", "localhost", "[::1]")))
    assert not any(map(is_loopback, ("0.0.0.0", "::", "10.0.0.5", "survey.example")))
    assert Settings(environment="development", host="127.0.0.1").secret_key == DEVELOPMENT_SECRET
    real = Settings(environment="development", host="0.0.0.0", secret_key="s" * 32)
    assert real.host == "0.0.0.0"
