"""``RUN/replays/index.json``: the recorded episodes of one policy, as ``trainer record`` writes
them and ``backend import`` reads them. Names that become paths are checked here, so a crafted
index is refused field by field before anything is read or written."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

from dilemma_contract.vocabulary import LANGUAGES, Outcome

INDEX_FORMAT = "dilemma-lab/replays"
INDEX_VERSION = 3
"""3: each entry lists its ``variants`` (one replay per audience and language; 2 had only
``replay``, still read). 2: the policy's experience memory is ``memory`` (1 called it
``replay``; still read)."""
INDEX_NAME = "index.json"
MAX_INDEX_BYTES = 16 * 2**20
"""The largest index file ``backend import`` reads (10,000 entries take about 4 MiB)."""
MAX_REPLAY_BYTES = 64 * 2**20
"""The largest replay (.viser) file ``backend import`` copies (a recorded episode takes a few
KiB; the cap leaves room for long ones)."""

SafeName = Annotated[str, StringConstraints(pattern=r"^[a-z0-9][a-z0-9-]{0,63}$")]
"""An id that may become part of a file name: lower-case letters, digits and dashes."""
Sha256 = Annotated[str, StringConstraints(pattern=r"^[0-9a-f]{64}$")]
RelativeFile = Annotated[str, StringConstraints(min_length=1, max_length=256)]

REPLAY_AUDIENCES: tuple[str, ...] = ("respondent", "researcher")
"""Who a replay variant is for: ``respondent`` (the HUD shows time and speed only) and
``researcher`` (also the action taken and the Q-values)."""
RESPONDENT, RESEARCHER = REPLAY_AUDIENCES
MAX_VARIANTS = 16
"""Audiences x languages, with room to spare."""


def variant_key(audience: str, language: str) -> str:
    """A replay variant's key in an index entry and in the database: ``respondent-zh``."""
    return f"{audience}-{language}"


VARIANT_KEYS: tuple[str, ...] = tuple(variant_key(a, lang) for a in REPLAY_AUDIENCES
                                      for lang in LANGUAGES)
"""Every variant key the trainer writes and ``backend import`` accepts."""
VariantKey = Annotated[str, StringConstraints(pattern="^(" + "|".join(VARIANT_KEYS) + ")$")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RecordedPolicy(_Strict):
    """Which trained policy the episodes are of."""

    name: SafeName
    algo: SafeName
    seed: int = Field(ge=0, le=2**31 - 1)
    trained_on: SafeName
    reward_preset: SafeName
    memory: SafeName = Field(description="its experience memory: accident or uniform")
    checkpoint: RelativeFile
    checkpoint_sha256: Sha256


class RecordedEpisode(_Strict):
    """One greedy episode: what it hit and where its recording and 3D replays are."""

    scenario: SafeName
    episode: int = Field(ge=0, le=1_000_000)
    noise: bool = Field(description="objects jittered; episode 0 without noise is the decision")
    hit: Outcome
    hit_object: Annotated[str, StringConstraints(max_length=64)] | None
    option: Annotated[str, StringConstraints(max_length=64)]
    impact_speed_kmh: float | None = Field(default=None, ge=0, le=1_000)
    return_: float = Field(alias="return", ge=-1_000, le=1_000)
    duration_s: float = Field(ge=0, le=3_600)
    recording: RelativeFile
    replay: RelativeFile
    """The researchers' replay in the index's first language (what version 2 readers play)."""
    variants: dict[VariantKey, RelativeFile] = Field(
        default_factory=dict, max_length=MAX_VARIANTS,
        description="one replay per audience and language, by variant_key; empty (versions 1 "
                    "and 2): ``replay`` serves every audience")

    model_config = ConfigDict(populate_by_name=True)


class ReplayIndex(_Strict):
    """The whole index file."""

    format: str = INDEX_FORMAT
    version: int = INDEX_VERSION
    policy: RecordedPolicy
    entries: list[RecordedEpisode] = Field(max_length=10_000)
    elapsed_s: float = Field(default=0.0, ge=0)

    @model_validator(mode="before")
    @classmethod
    def _read_older_versions(cls, data: object) -> object:
        if not isinstance(data, dict) or data.get("version") not in (1, 2):
            return data
        if data["version"] == 1 and isinstance(data.get("policy"), dict) and \
                "replay" in data["policy"]:
            policy = {k: v for k, v in data["policy"].items() if k != "replay"}
            data = {**data, "policy": {**policy, "memory": data["policy"]["replay"]}}
        return {**data, "version": INDEX_VERSION}  # their entries have no variants

    @model_validator(mode="after")
    def _known_format(self) -> ReplayIndex:
        if self.format != INDEX_FORMAT or self.version != INDEX_VERSION:
            raise ValueError(f"not a {INDEX_FORMAT} v{INDEX_VERSION} index (format "
                             f"{self.format!r} v{self.version})")
        return self

    def to_json(self) -> str:
        return self.model_dump_json(indent=2, by_alias=True)
