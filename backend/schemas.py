"""Request and response models of the survey API; every field validated, unknown fields refused."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Locale = Literal["en", "zh"]
Gender = Literal["female", "male", "other", "prefer-not-to-say"]
WouldOwn = Literal["yes", "no", "unsure"]
AgeBand = Literal["18-24", "25-34", "35-44", "45-54", "55-64", "65+"]
MAX_ANSWER_MS = 3_600_000
NO_CONTROL_CHARACTERS = r"^[^\x00-\x1f\x7f]*$"
"""Free text a request may carry: no NUL or other control character (PostgreSQL refuses NUL
in text, and none belongs in an id, an e-mail or a filter)."""
PORTABLE_PARTICIPANT_ID = r"^[!-*,-<>?A-~][ -~]*$"
"""What the schema promises a participant id may be: printable ASCII, not starting with a
space, =, + or @ (the server accepts any printable text; this is the part every panel uses)."""


class ErrorOut(BaseModel):
    """Every refusal (4xx) but a validation error: what is wrong, naming the field."""

    detail: str


class FieldError(BaseModel):
    loc: list[str | int] = Field(description="Where: body, query or path, then the field")
    msg: str


class ValidationErrorOut(BaseModel):
    """A 422: the fields refused, in one line and one by one."""

    detail: str = Field(description="`field: what is wrong`, joined by `; `")
    errors: list[FieldError]


def refusals(*codes: int) -> dict[int | str, dict]:
    """The OpenAPI ``responses`` of a route that refuses with these codes (and 400, 422)."""
    meanings = {401: "no session, or it expired", 403: "not allowed yet, or not to you",
                404: "no such item", 409: "conflicts with what is stored",
                429: "too many requests; try again later"}
    documented: dict[int | str, dict] = {
        code: {"model": ErrorOut, "description": meanings[code]} for code in codes}
    documented[400] = {"model": ErrorOut, "description": "the body could not be read (not "
                                                         "UTF-8 JSON)"}
    documented[422] = {"model": ValidationErrorOut, "description": "a field is invalid"}
    return documented


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SessionStart(_Request):
    consent: Literal[True] = Field(description="The respondent agreed to take part (must be "
                                               "true: the survey starts only with consent)")
    locale: Locale = "en"
    participant_id: str | None = Field(default=None, min_length=1, max_length=64,
                                       description="A recruiting panel's id (e.g. ?pid=): any "
                                                   "printable text, e-mails and dotted ids too",
                                       json_schema_extra={"pattern": PORTABLE_PARTICIPANT_ID})

    @field_validator("participant_id")
    @classmethod
    def _printable(cls, value: str | None) -> str | None:
        if value is not None and not value.isprintable():
            raise ValueError("must be printable text, without control characters")
        if value is not None and value.startswith(("=", "+", "@")):
            raise ValueError("must not start with =, + or @ (a spreadsheet would run it)")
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


class Tier1Out(SessionOut):
    next: NextOut = Field(description="The first dilemma, saving the browser a round trip")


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
    low: float | None = Field(description="The share's 95% Wilson interval, lower bound (None "
                                          "before anyone answered)")
    high: float | None = Field(description="Its upper bound")


class PolicyDecision(BaseModel):
    """What one policy decided in a dilemma, named in plain words."""

    policy_id: str = Field(description="`<algo>/pooled` (a trained algorithm, its seeds "
                                       "pooled) or `reference/<name>`")
    kind: Literal["trained", "reference"]
    name: str
    option_id: str = Field(description="An option id, or `unlisted` / `none`")
    label: str
    same_as_yours: bool


class PolicyAgreement(BaseModel):
    """How often the respondent chose as one policy decided."""

    policy_id: str
    kind: Literal["trained", "reference"]
    name: str
    agreed: int
    dilemmas: int = Field(description="Dilemmas the respondent answered that the policy "
                                      "decided")


class ScenarioResult(BaseModel):
    scenario_id: str
    title: str
    your_option: str | None
    your_label: str | None
    everyone: list[OptionShare]
    respondents: int
    decisions: list[PolicyDecision]
    replays: list[PolicyReplay]


class ResultsOut(BaseModel):
    results: list[ScenarioResult]
    profile: list[PolicyAgreement] = Field(description="Trained algorithms first, then the "
                                                       "reference policies")
    completion_redirect_url: str | None = Field(
        description="The panel's return URL, only for a respondent who came with a panel id")
    completion_redirect_auto_s: int = Field(
        description="Seconds after which the page follows that URL by itself (0: never)")


class StudyOut(BaseModel):
    """What the consent page says about who runs the study (public, from the settings)."""

    contact: str | None
    ethics_reference: str | None


class AlgorithmOut(BaseModel):
    id: str = Field(description="The algorithm's name in policies and replays (`algo`)")
    label: dict[str, str] = Field(description="Its display name in every language")
    plain: dict[str, str] = Field(description="What respondents read for it, in plain words "
                                              "(researchers' names stay on the dashboard)")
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
