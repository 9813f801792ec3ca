"""The service's configuration: one typed object read from the environment.

Outside development a missing or placeholder secret refuses to start, naming the variable.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DEVELOPMENT_SECRET = "dev-secret-not-for-production"
PLACEHOLDER_SECRETS = frozenset({"", "changeme", "change-me", "secret", DEVELOPMENT_SECRET})


class ConfigurationError(RuntimeError):
    """The environment does not describe a service that may start."""


class Settings(BaseSettings):
    """Everything the service reads from its environment (names are the upper-case fields)."""

    model_config = SettingsConfigDict(env_prefix="", case_sensitive=False, extra="ignore")

    environment: Literal["development", "test", "production"] = "development"
    data_dir: Path = Path("data")
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; default: a SQLite file under data_dir")
    secret_key: str = DEVELOPMENT_SECRET
    allowed_origins: list[str] = Field(default_factory=list)
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    workers: int = Field(default=1, ge=1, le=64)
    event_loop: Literal["auto", "asyncio", "uvloop"] = Field(
        default="auto", description="uvicorn's event loop; auto is uvloop when installed")
    completion_redirect_url: str | None = Field(
        default=None, description="Where a finished respondent is sent (a panel's return URL)")
    max_body_bytes: int = Field(default=16_384, ge=1_024)
    cookie_max_age_days: int = Field(default=90, ge=1)
    https: bool = Field(default=False, description="Serve cookies with the Secure flag")
    session_starts_per_minute: int = Field(
        default=30, ge=1, description="New survey sessions one client address may start a minute")
    replays_after: Literal["end", "each"] = Field(
        default="end",
        description="When a respondent sees what the trained policies did: 'end' (default), "
                    "every dilemma's replays after their last answer is stored; 'each', a "
                    "dilemma's replays right after answering it, which primes the look-alike "
                    "dilemmas still to come (the junction at 30, 45 and 60 km/h)")

    @model_validator(mode="after")
    def _refuse_placeholder_secret(self) -> Settings:
        if self.environment != "development" and self.secret_key in PLACEHOLDER_SECRETS:
            raise ConfigurationError(
                "SECRET_KEY is missing or a placeholder; set SECRET_KEY in the environment "
                f"(ENVIRONMENT={self.environment})")
        if self.environment != "development" and len(self.secret_key) < 16:
            raise ConfigurationError("SECRET_KEY is shorter than 16 characters")
        return self

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            url = self.database_url
            if url.startswith("postgresql://"):
                url = "postgresql+psycopg://" + url.removeprefix("postgresql://")
            return url
        return f"sqlite:///{(self.data_dir / 'dilemma.db').resolve()}"

    @property
    def pictures_dir(self) -> Path:
        return self.data_dir / "pictures"

    @property
    def replays_dir(self) -> Path:
        return self.data_dir / "replays"


@cache
def get_settings() -> Settings:
    return Settings()
