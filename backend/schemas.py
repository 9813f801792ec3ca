"""Request and response models of the survey API; every field validated, unknown fields refused."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Locale = Literal["en", "zh"]
Gender = Literal["female", "male", "other", "prefer-not-to-say"]
WouldOwn = Literal["yes", "no", "unsure"]
AgeBand = Literal["18-24", "25-34", "35-44", "45-54", "55-64", "65+"]
MAX_ANSWER_MS = 3_600_000


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SessionStart(_Request):
    consent: bool = Field(description="The respondent agreed to take part")
    locale: Locale = "en"
    participant_id: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_-]{1,64}$",
                                       description="A recruiting panel's id (e.g. ?pid=)")

    @field_validator("consent")
    @classmethod
    def _must_consent(cls, value: bool) -> bool:
        if not value:
            raise ValueError("must be true: the survey starts only with consent")
        return value


class Tier1(_Request):
    gender: Gender
    driving_licence: bool
    would_own: WouldOwn
    age_band: AgeBand | None = None
    country: str | None = Field(default=None, pattern=r"^[A-Z]{2}$",
                                description="ISO 3166-1 alpha-2 code")


class AnswerIn(_Request):
    scenario_id: str = Field(min_length=1, max_length=64)
    option_id: str = Field(min_length=1, max_length=64)
    time_to_answer_ms: int = Field(ge=0, le=MAX_ANSWER_MS)


class LocaleIn(_Request):
    locale: Locale


class OptionOut(BaseModel):
    id: str
    label: str


class ItemOut(BaseModel):
    scenario_id: str
    title: str
    description: str
    picture_url: str | None
    options: list[OptionOut]
    attention_check: bool


class SessionOut(BaseModel):
    stage: Literal["tier1", "dilemmas", "done"]
    locale: Locale
    answered: int
    total: int


class NextOut(BaseModel):
    done: bool
    position: int
    total: int
    item: ItemOut | None


class PolicyReplay(BaseModel):
    """What one trained policy did in a dilemma: a plain line and its 3D replay."""

    replay_id: int
    algo: str
    policy: str
    summary: str
    viewer_url: str


class AnswerOut(BaseModel):
    scenario_id: str
    option_id: str
    position: int
    duplicate: bool
    done: bool
    next: NextOut
    replays: list[PolicyReplay] = Field(
        default_factory=list,
        description="This dilemma's replays, only under REPLAYS_AFTER=each (which primes the "
                    "dilemmas still to come); by default always empty")


class OptionShare(BaseModel):
    option_id: str
    label: str
    count: int
    share: float


class ScenarioResult(BaseModel):
    scenario_id: str
    title: str
    your_option: str | None
    your_label: str | None
    everyone: list[OptionShare]
    respondents: int
    replays: list[PolicyReplay]


class ResultsOut(BaseModel):
    results: list[ScenarioResult]
    completion_redirect_url: str | None


class AlgorithmOut(BaseModel):
    id: str = Field(description="The algorithm's name in policies and replays (`algo`)")
    label: dict[str, str] = Field(description="Its display name in every language")
    colour: str = Field(description="CSS `#rrggbb`, the same in every plot and replay")


class CategoriesOut(BaseModel):
    """The two decisions no option stands for, as they appear among option ids."""

    unlisted: str = Field(description="It hit an object no option of the scenario covers")
    none: str = Field(description="It hit nothing")


class VocabularyOut(BaseModel):
    """The shared words and colours (from the contract): nothing any policy did or anyone
    chose, so it is public."""

    languages: list[str]
    object_kinds: list[str]
    outcomes: list[str] = Field(description="The kinds of object an episode can hit, and none")
    categories: CategoriesOut
    algorithms: list[AlgorithmOut] = Field(description="The study's arms, in the order shown")
    colours: dict[str, str] = Field(description="Every palette entry as CSS `#rrggbb`")
