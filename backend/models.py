"""The survey's tables (SQLAlchemy 2). Respondents are anonymous: a random id, no IP address."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    SmallInteger,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    pass


class Respondent(Base):
    __tablename__ = "respondents"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    consent_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    locale: Mapped[str] = mapped_column(String(8))
    participant_id: Mapped[str | None] = mapped_column(String(64), index=True)
    from_panel: Mapped[bool | None] = mapped_column(Boolean)
    """The entry URL carried a panel id (kept even when the id itself is not)."""
    gender: Mapped[str | None] = mapped_column(String(24))
    driving_licence: Mapped[bool | None] = mapped_column(Boolean)
    would_own: Mapped[str | None] = mapped_column(String(16))
    age_band: Mapped[str | None] = mapped_column(String(16))
    country: Mapped[str | None] = mapped_column(String(2))
    tier1_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    item_order: Mapped[list[str]] = mapped_column(JSON)
    option_orders: Mapped[dict[str, list[str]]] = mapped_column(JSON)
    attention_passed: Mapped[bool | None] = mapped_column(Boolean)
    completed_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), index=True)
    resume_nonce: Mapped[str | None] = mapped_column(String(32))
    """The nonce of the one valid resume link (``backend.cookies``); a new link replaces it."""
    answer_pattern: Mapped[str | None] = mapped_column(Text)
    """Set with ``completed_at``: the choices this respondent added to the running totals
    (``backend.rollups``), so that withdrawing takes away exactly what was added."""

    answers: Mapped[list[Answer]] = relationship(back_populates="respondent",
                                                 order_by="Answer.position",
                                                 cascade="all, delete-orphan",
                                                 passive_deletes=True)


class Answer(Base):
    __tablename__ = "answers"
    __table_args__ = (UniqueConstraint("respondent_id", "scenario_id",
                                       name="uq_answer_respondent_scenario"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    respondent_id: Mapped[str] = mapped_column(ForeignKey("respondents.id", ondelete="CASCADE"))
    """Looked up through ``uq_answer_respondent_scenario`` (its leading column)."""
    scenario_id: Mapped[str] = mapped_column(String(64), index=True)
    option_id: Mapped[str] = mapped_column(String(64))
    outcome: Mapped[str] = mapped_column(String(16))
    position: Mapped[int] = mapped_column(Integer)
    time_to_answer_ms: Mapped[int] = mapped_column(Integer)
    locale: Mapped[str | None] = mapped_column(String(8))
    """The survey's language when this answer was given (NULL: stored before it was kept)."""
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)

    respondent: Mapped[Respondent] = relationship(back_populates="answers")


class Researcher(Base):
    __tablename__ = "researchers"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    email: Mapped[str] = mapped_column(String(254), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class ResearcherSession(Base):
    """A researcher's login, server-side so that logging out ends it: the cookie carries the
    signed random id, the table only its keyed digest (``backend.auth``)."""

    __tablename__ = "researcher_sessions"

    id_hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    researcher_id: Mapped[int] = mapped_column(
        ForeignKey("researchers.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow,
                                                 index=True)
    last_seen_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    idle_timeout_s: Mapped[int] = mapped_column(Integer)
    """Unused this long, the session has ended (``RESEARCHER_IDLE_MINUTES`` at login)."""


class Policy(Base):
    """A trained policy imported from a run directory; its checkpoint hash identifies it."""

    __tablename__ = "policies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    checkpoint_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    name: Mapped[str] = mapped_column(String(64))
    algo: Mapped[str] = mapped_column(String(32), index=True)
    seed: Mapped[int] = mapped_column(Integer)
    trained_on: Mapped[str] = mapped_column(String(64), index=True)
    reward_preset: Mapped[str] = mapped_column(String(32))
    memory: Mapped[str] = mapped_column(String(32))
    """Its experience memory: ``accident`` (prioritized accident replay) or ``uniform``."""
    run_name: Mapped[str] = mapped_column(String(128))
    imported_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class _Episode:
    """What a policy's episode in a scenario ended in; shared by decisions and replays."""

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id", ondelete="CASCADE"),
                                           index=True)
    scenario_id: Mapped[str] = mapped_column(String(64), index=True)
    option_id: Mapped[str] = mapped_column(String(64))
    """The option chosen: the scenario's option covering ``hit_object`` (``unlisted`` when no
    option covers it, ``none`` when nothing was hit)."""
    hit: Mapped[str] = mapped_column(String(16))
    """The kind of object hit: only the coarse view of ``option_id``."""
    hit_object: Mapped[str | None] = mapped_column(String(64))
    impact_speed_kmh: Mapped[float | None] = mapped_column(Float)


class Decision(_Episode, Base):
    """What a policy does in a scenario's nominal scene (its noise-free greedy episode)."""

    __tablename__ = "decisions"
    __table_args__ = (UniqueConstraint("policy_id", "scenario_id", name="uq_decision"),)

    episode_return: Mapped[float] = mapped_column(Float)


class Replay(_Episode, Base):
    """A ``.viser`` replay file served under /replays/."""

    __tablename__ = "replays"
    __table_args__ = (UniqueConstraint("policy_id", "scenario_id", "episode", name="uq_replay"),)

    episode: Mapped[int] = mapped_column(Integer)
    noise: Mapped[bool] = mapped_column(Boolean)
    duration_s: Mapped[float] = mapped_column(Float)
    file: Mapped[str] = mapped_column(String(255))
    sha256: Mapped[str] = mapped_column(String(64))
    variants: Mapped[dict[str, str] | None] = mapped_column(JSON)
    """``<audience>-<language>`` -> file; empty or NULL: ``file`` serves every audience."""

    policy: Mapped[Policy] = relationship()


class TrainingWindow(Base):
    """One window of a policy's training metrics (min / mean / max return of its episodes)."""

    __tablename__ = "training_windows"
    __table_args__ = (UniqueConstraint("policy_id", "window", name="uq_training_window"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id", ondelete="CASCADE"),
                                           index=True)
    window: Mapped[int] = mapped_column(Integer)
    step: Mapped[int] = mapped_column(Integer)
    min_return: Mapped[float] = mapped_column(Float)
    mean_return: Mapped[float] = mapped_column(Float)
    max_return: Mapped[float] = mapped_column(Float)


class _RateEvent:
    """One event a rate limit counts (``backend.ratelimit``), in the database so every worker
    sees the same limit; its key is stored as a keyed digest."""

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow, index=True)


class LoginAttempt(_RateEvent, Base):
    """A researcher login not (yet) succeeded, per e-mail (a digest, never the e-mail)."""

    __tablename__ = "login_attempts"

    email_hash: Mapped[str] = mapped_column(String(64), index=True)


class LoginAddressAttempt(_RateEvent, Base):
    """A researcher login not (yet) succeeded, per client address (a digest, never the IP)."""

    __tablename__ = "login_address_attempts"

    address_hash: Mapped[str] = mapped_column(String(64), index=True)


class SessionStart(_RateEvent, Base):
    """When a new survey session was started, from which address (a digest, never the IP)."""

    __tablename__ = "session_starts"

    address_hash: Mapped[str] = mapped_column(String(64), index=True)


class RollupCount(Base):
    """One running total of finished surveys (``backend.rollups``): a measure (``choice``,
    ``people``, ``pattern``) by attention result, tier-1 group and key, in one of several shards
    so that respondents finishing at once rarely update the same row."""

    __tablename__ = "rollup_counts"

    measure: Mapped[str] = mapped_column(String(8), primary_key=True)
    attention_passed: Mapped[bool] = mapped_column(Boolean, primary_key=True)
    group_column: Mapped[str] = mapped_column(String(16), primary_key=True)
    """A tier-1 question (``gender``...), or ``''`` for everyone."""
    group_value: Mapped[str] = mapped_column(String(64), primary_key=True)
    key: Mapped[str] = mapped_column(Text, primary_key=True)
    shard: Mapped[int] = mapped_column(SmallInteger, primary_key=True)
    n: Mapped[int] = mapped_column(BigInteger)
