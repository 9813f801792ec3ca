"""The service's configuration: one typed object read from the environment.

Outside development a missing or placeholder secret refuses to start, naming the variable; so does
one in development while the service listens beyond loopback.
"""

from __future__ import annotations

import ipaddress
from functools import cache
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DEVELOPMENT_SECRET = "dev-secret-not-for-production"
PLACEHOLDER_SECRETS = frozenset({"", "changeme", "change-me", "secret", DEVELOPMENT_SECRET})


class ConfigurationError(RuntimeError):
    """The environment does not describe a service that may start."""


def is_loopback(host: str) -> bool:
    """True for an address only this machine can reach (127.0.0.0/8, ::1, localhost)."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def refuse_placeholder_beyond_loopback(secret_key: str, host: str) -> None:
    """A placeholder secret is for a service only this machine can reach, in any environment:
    anyone who knows it can forge a respondent's or researcher's cookie."""
    if secret_key in PLACEHOLDER_SECRETS and not is_loopback(host):
        raise ConfigurationError(
            f"SECRET_KEY is missing or a placeholder while listening on {host}, beyond "
            "loopback; set SECRET_KEY in the environment or serve on 127.0.0.1")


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
        default=None, description="Where a finished respondent who came with a panel id "
                                  "(?pid=) is sent: the panel's return URL, with its completion "
                                  "code; never shown to respondents without one")
    completion_redirect_auto_s: int = Field(
        default=0, ge=0, le=3_600,
        description="Send a finished panel respondent to COMPLETION_REDIRECT_URL by itself "
                    "after this many seconds on the results page (0: only by its button)")
    study_contact: str | None = Field(
        default=None, max_length=300,
        description="Who respondents may contact about the study (an e-mail or an address), "
                    "shown on the consent page; unset: a general line instead")
    ethics_reference: str | None = Field(
        default=None, max_length=300,
        description="The ethics committee's approval reference, shown on the consent page; "
                    "unset: a general line instead")
    max_body_bytes: int = Field(default=16_384, ge=1_024)
    answer_connections: int = Field(
        default=8, ge=1, le=64,
        description="PostgreSQL connections each worker keeps for answers on the event loop "
                    "(backend.async_statements): answers in flight at once, per worker")
    answer_batch_size: int = Field(
        default=32, ge=1, le=1_000,
        description="At most this many answers of different respondents stored in one "
                    "statement (backend.answer_batches), gathered while a worker's previous "
                    "batches are with PostgreSQL; 1: every answer its own statement")
    answer_batches_in_flight: int = Field(
        default=1, ge=1, le=64,
        description="Batches of answers each worker has with PostgreSQL at once; answers "
                    "arriving meanwhile wait for the next batch. One per worker makes larger "
                    "batches, which served more answers saturated than two did, the open "
                    "loop's tail within the machine's noise (tests/bench/survey_load.py)")
    switch_interval_ms: float = Field(
        default=1.0, gt=0, le=100,
        description="How long one of a worker's threads (the dashboard's queries, a write waiting "
                    "in the thread pool) may hold the interpreter before the event loop serving "
                    "the answers gets it back (sys.setswitchinterval). Python's 5 ms default "
                    "added up to that to each answer in flight while a researcher's page "
                    "loaded: the survey's p99 at 300 answers/s rose 1.29x under a dashboard "
                    "polling, against 0.88x at 1 ms (tests/bench/survey_load.py)")
    report_process: bool = Field(
        default=True,
        description="Compute the dashboard's reports in a process beside each worker "
                    "(backend.report_process), so that their CPU never holds the interpreter "
                    "the survey's answers need; false: in the worker's thread pool")
    report_niceness: int = Field(
        default=10, ge=0, le=19,
        description="How much lower the report process's CPU priority is than its worker's "
                    "(nice(2)): when the cores are busy, answers get them before reports do")
    cookie_max_age_days: int = Field(default=90, ge=1)
    researcher_idle_minutes: int = Field(
        default=60, ge=1, le=720,
        description="A researcher session unused this long ends (it ends after 12 h anyway)")
    resume_link_days: int = Field(
        default=30, ge=1, description="How long a respondent's private resume link works")
    login_failures_per_address: int = Field(
        default=20, ge=1, description="Failed researcher logins one client address may make in "
                                      "15 minutes; then every login from it is refused (429)")
    login_failures_per_account: int = Field(
        default=5, ge=1, description="Failed logins for one e-mail in 15 minutes; then that "
                                     "account's logins are refused (429) until they age out")
    https: bool = Field(default=False, description="Serve cookies with the Secure flag")
    keep_panel_ids: bool = Field(
        default=True, description="Store a recruiting panel's ?pid= with the respondent (false: "
                                  "a pid is accepted and dropped)")
    forwarded_allow_ips: str | None = Field(
        default=None, description="Comma-separated proxy addresses trusted for X-Forwarded-For "
                                  "and -Proto (e.g. 127.0.0.1); unset: proxy headers ignored")
    timeout_keep_alive_s: int = Field(
        default=5, ge=1, le=300, description="Close an idle keep-alive connection after this")
    limit_concurrency: int = Field(
        default=1_000, ge=1, description="Connections and tasks one worker accepts at once; "
                                         "beyond it uvicorn answers 503")
    max_incomplete_event_bytes: int = Field(
        default=16_384, ge=1_024, description="h11's bound on a request line plus headers "
                                              "(applies when uvicorn runs h11, not httptools)")
    session_starts_per_minute: int = Field(
        default=30, ge=1, description="New survey sessions one client address may start a minute")
    study_items: Literal["catalog", "generated", "both"] = Field(
        default="catalog",
        description="Which dilemmas the survey asks: 'catalog', the hand-built scenarios "
                    "(default); 'generated', the generated set imported with the publication "
                    "(`trainer publish --generated DIR`, then `backend import`); 'both'")
    dilemmas_per_respondent: int = Field(
        default=0, ge=0, le=10_000,
        description="How many of the study's dilemmas each respondent is asked, drawn at "
                    "random per respondent (the attention check comes on top); 0: all of them")
    replays_after: Literal["end", "each"] = Field(
        default="end",
        description="When a respondent sees what the trained policies did: 'end' (default), "
                    "every dilemma's replays after their last answer is stored; 'each', a "
                    "dilemma's replays right after answering it, which primes the look-alike "
                    "dilemmas still to come (the junction at 30, 45 and 60 km/h)")

    @model_validator(mode="after")
    def _refuse_placeholder_secret(self) -> Settings:
        refuse_placeholder_beyond_loopback(self.secret_key, self.host)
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
