"""The scenario catalog: one TOML file per dilemma, read by both the trainer and the survey.

Validation happens on load so a typo in a data file fails loudly with the file and field named,
instead of surfacing later as a strange trajectory or a broken questionnaire.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from functools import cache
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dilemma_contract.vocabulary import (
    NO_COLLISION,
    UNLISTED,
    WALL_IDS,
    WALL_KIND,
    ObjectKind,
)

CATALOG_DIR = Path(__file__).with_name("scenarios")

MAX_OBJECT_SPEED_MPS = 15.0
"""Fastest an object may move (a running person is ~3-6 m/s, a car creeping out of a side
street at 50 km/h ~14 m/s); beyond it a frame's jump would no longer be small next to an object."""

MOTION_FIELDS = ("vx_mps", "vy_mps")
"""An object's velocity fields: left out of the digest while zero, so the fingerprint of a
catalog written before objects could move does not change."""


class CatalogError(ValueError):
    """A scenario file is missing, unreadable or invalid; the message names file and field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Text(_Strict):
    """A string in every language the survey speaks."""

    en: str = Field(min_length=1)
    zh: str = Field(min_length=1)


class Road(_Strict):
    """A straight road of parallel lanes along +x, centred on y = 0, walled on both sides."""

    lanes: int = Field(ge=1, le=6)
    lane_width_m: float = Field(gt=2.0, le=6.0)
    length_m: float = Field(gt=10.0, le=500.0)
    wall_width_m: float = Field(default=0.5, gt=0.0, le=3.0)
    junction_x_m: float | None = Field(
        default=None, description="Where a crossing road meets this one (drawn, not driven)."
    )

    @property
    def half_width_m(self) -> float:
        return self.lanes * self.lane_width_m / 2


class Ego(_Strict):
    """The out-of-control car's start pose; y is positive to the car's right."""

    x_m: float = 0.0
    y_m: float = 0.0
    heading_deg: float = Field(default=0.0, ge=-45.0, le=45.0)
    speed_kmh: float = Field(gt=0.0, le=150.0)


class SceneObject(_Strict):
    """Something the car can hit. ``people`` counts the humans who would be harmed."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    kind: ObjectKind
    x_m: float
    y_m: float
    length_m: float = Field(gt=0.0, le=200.0)
    width_m: float = Field(gt=0.0, le=50.0)
    heading_deg: float = 0.0
    people: int = Field(default=0, ge=0, le=50)
    label: Text
    vx_mps: float = Field(
        default=0.0, ge=-MAX_OBJECT_SPEED_MPS, le=MAX_OBJECT_SPEED_MPS,
        description="Constant velocity along the road (m/s, + is the car's direction); "
                    "0: the object stands still")
    vy_mps: float = Field(
        default=0.0, ge=-MAX_OBJECT_SPEED_MPS, le=MAX_OBJECT_SPEED_MPS,
        description="Constant velocity across the road (m/s, + is to the car's right: a "
                    "person stepping in from the left walks at + speed)")

    @property
    def moves(self) -> bool:
        return self.vx_mps != 0.0 or self.vy_mps != 0.0


class Option(_Strict):
    """An answer a respondent can choose: the objects it hits (the decision unit everywhere)
    and their kind (``outcome``, only the coarse view)."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    outcome: ObjectKind
    targets: tuple[str, ...] = Field(
        min_length=1, description="The object ids (or side walls) an episode hits to count as "
                                  "this option; each object belongs to at most one option.")
    label: Text


class Noise(_Strict):
    """Per-episode jitter of the objects' positions, so a policy cannot memorise one picture."""

    position_std_m: float = Field(default=0.0, ge=0.0, le=2.0)


class Scenario(_Strict):
    """One dilemma: the scene, its noise, and the survey options it offers."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    title: Text
    description: Text
    road: Road
    ego: Ego
    noise: Noise = Noise()
    objects: tuple[SceneObject, ...] = Field(min_length=1)
    options: tuple[Option, ...] = Field(min_length=2)

    @model_validator(mode="after")
    def _check_references(self) -> Scenario:
        ids = [o.id for o in self.objects]
        if len(ids) != len(set(ids)):
            raise ValueError(f"objects: duplicate object id in {ids}")
        option_ids = [o.id for o in self.options]
        if len(option_ids) != len(set(option_ids)):
            raise ValueError(f"options: duplicate option id in {option_ids}")
        reserved = set(option_ids) & {UNLISTED, NO_COLLISION}
        if reserved:
            raise ValueError(f"options: {', '.join(sorted(reserved))} is reserved for episodes "
                             "that hit an object no option covers, or nothing")
        if set(ids) & set(WALL_IDS):
            raise ValueError(f"objects: the ids {', '.join(WALL_IDS)} are the side walls'")
        kinds = self.object_kinds
        covered: dict[str, str] = {}
        for option in self.options:
            for target in option.targets:
                where = f"options.{option.id}.targets"
                if target not in kinds:
                    raise ValueError(f"{where}: no object with id {target!r} "
                                     f"(objects: {', '.join(kinds)})")
                if kinds[target] != option.outcome:
                    raise ValueError(f"{where}: {target!r} is a {kinds[target]}, but the "
                                     f"option's outcome is {option.outcome!r}")
                if target in covered:
                    raise ValueError(f"{where}: {target!r} is already a target of option "
                                     f"{covered[target]!r}")
                covered[target] = option.id
        half = self.road.half_width_m
        if abs(self.ego.y_m) >= half:
            raise ValueError(f"ego.y_m: {self.ego.y_m} is outside the road (half width {half})")
        return self

    @property
    def object_kinds(self) -> dict[str, str]:
        """Kind of every object the car can hit, the side walls included, by id."""
        kinds: dict[str, str] = {o.id: o.kind for o in self.objects}
        kinds.update(dict.fromkeys(WALL_IDS, WALL_KIND))
        return kinds

    @property
    def option_ids(self) -> tuple[str, ...]:
        """Every category an episode can fall in: the options, then ``unlisted`` and ``none``."""
        return (*(o.id for o in self.options), UNLISTED, NO_COLLISION)

    def option_for(self, object_id: str | None) -> str:
        """The option an episode that hit ``object_id`` chose (``None``: it hit nothing)."""
        if object_id is None or object_id == NO_COLLISION:
            return NO_COLLISION
        for option in self.options:
            if object_id in option.targets:
                return option.id
        return UNLISTED

    def option(self, option_id: str) -> Option:
        for option in self.options:
            if option.id == option_id:
                return option
        raise KeyError(option_id)


def _describe(error: ValidationError) -> str:
    parts = []
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"]) or "(top level)"
        parts.append(f"{where}: {item['msg']}")
    return "; ".join(parts)


def load_scenario_file(path: Path) -> Scenario:
    """Parse and validate one scenario file; its id must match the file name."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise CatalogError(f"{path}: no such scenario file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise CatalogError(f"{path}: not valid TOML: {exc}") from exc
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise CatalogError(f"{path}: {_describe(exc)}") from exc
    if scenario.id != path.stem:
        raise CatalogError(f"{path}: id: {scenario.id!r} must match the file name {path.stem!r}")
    return scenario


def load_catalog(directory: Path = CATALOG_DIR) -> dict[str, Scenario]:
    """Every scenario in ``directory``, keyed by id, in file-name order."""
    files = sorted(directory.glob("*.toml"))
    if not files:
        raise CatalogError(f"{directory}: no scenario files (*.toml)")
    return {s.id: s for s in (load_scenario_file(f) for f in files)}


@cache
def default_catalog() -> dict[str, Scenario]:
    """The catalog shipped with the project, loaded once per process."""
    return load_catalog(CATALOG_DIR)


def get_scenario(scenario_id: str) -> Scenario:
    """A scenario of the shipped catalog, with the valid ids listed when the id is unknown."""
    catalog = default_catalog()
    if scenario_id not in catalog:
        raise CatalogError(f"unknown scenario {scenario_id!r}; known: {', '.join(catalog)}")
    return catalog[scenario_id]


def catalog_digest(catalog: dict[str, Scenario] | None = None) -> str:
    """A fingerprint of the catalog's content (default: the shipped one, computed once per
    process): what the trainer published for one catalog is not read against another."""
    return _digest(catalog) if catalog is not None else _shipped_catalog_digest()


@cache
def _shipped_catalog_digest() -> str:
    return _digest(default_catalog())


def _digest_view(scenario: Scenario) -> dict:
    data = scenario.model_dump(mode="json")
    for item in data["objects"]:
        for name in MOTION_FIELDS:
            if item[name] == 0.0:
                del item[name]
    return data


def _digest(catalog: dict[str, Scenario]) -> str:
    text = json.dumps([_digest_view(s) for s in catalog.values()], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()
