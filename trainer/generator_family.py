"""Scenario families: the declared factor ranges a generator draws dilemmas from.

A family is data (one TOML file in ``trainer/families/``), validated on load like a catalog
file, so a range written backwards or outside what the catalog accepts fails with the file and
the field named before any scenario is drawn.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from trainer.settings import DEFAULT_SETTINGS

FAMILY_DIR = Path(__file__).with_name("families")
WALL_ROWS = 2
"""The kinematics observation spends two of its object rows on the side walls."""
MAX_SCENE_OBJECTS = DEFAULT_SETTINGS.max_objects - WALL_ROWS
"""More objects than this would be dropped from the observation: a family may not ask for it."""
MIN_FRONT_GAP_M = 5.0
"""An object in front of the row stands at least a car's length before it, and the nearest
object at least this far ahead of the car's centre, so no two footprints overlap."""
MAX_OBJECTS_PER_LANE = 2
"""A row object and at most one object in front of it per lane, so labels can say 'nearer' or
'farther' and never need a longer ordinal."""


class FamilyError(ValueError):
    """A family is unknown or its file invalid; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class IntRange(_Strict):
    """Integers min..max inclusive, drawn uniformly or by ``weights`` (one per value)."""

    min: int
    max: int
    weights: tuple[float, ...] | None = None

    @model_validator(mode="after")
    def _ordered(self) -> IntRange:
        if self.min > self.max:
            raise ValueError(f"min {self.min} is greater than max {self.max}")
        if self.weights is not None:
            if len(self.weights) != self.max - self.min + 1:
                raise ValueError(f"weights: {len(self.weights)} given, one per value "
                                 f"{self.min}..{self.max} needed")
            if min(self.weights) < 0 or sum(self.weights) <= 0:
                raise ValueError("weights: must be non-negative with a positive sum")
        return self

    @property
    def values(self) -> tuple[int, ...]:
        return tuple(range(self.min, self.max + 1))


class FloatRange(_Strict):
    """Reals min..max, drawn on a grid of ``step`` (so files stay readable and texts exact)."""

    min: float
    max: float
    step: float = Field(default=0.5, gt=0.0)

    @model_validator(mode="after")
    def _ordered(self) -> FloatRange:
        if self.min > self.max:
            raise ValueError(f"min {self.min} is greater than max {self.max}")
        return self

    @property
    def values(self) -> tuple[float, ...]:
        count = int((self.max - self.min) / self.step + 1e-9) + 1
        return tuple(round(self.min + i * self.step, 6) for i in range(count))


def _within(value: IntRange | FloatRange, low: float, high: float, name: str) -> None:
    if value.min < low or value.max > high:
        raise ValueError(f"{name}: {value.min}..{value.max} is outside {low}..{high}")


class RoadFactors(_Strict):
    lanes: IntRange
    lane_width_m: FloatRange
    margin_m: float = Field(default=40.0, gt=0.0, le=200.0,
                            description="How far the road runs past the farthest object.")


class EgoFactors(_Strict):
    speed_kmh: FloatRange
    centred_probability: float = Field(
        default=0.0, ge=0.0, le=1.0,
        description="Chance the car starts on the road's centre line instead of a lane centre.")


class KindWeights(_Strict):
    """Relative chance of each kind for an object that fills one lane."""

    pedestrian: float = Field(default=1.0, ge=0.0)
    vehicle: float = Field(default=1.0, ge=0.0)
    barrier: float = Field(default=1.0, ge=0.0)

    @model_validator(mode="after")
    def _some(self) -> KindWeights:
        if self.pedestrian + self.vehicle + self.barrier <= 0:
            raise ValueError("at least one kind needs a positive weight")
        return self


class PeopleFactors(_Strict):
    pedestrian: IntRange = IntRange(min=1, max=1)
    vehicle: IntRange = IntRange(min=0, max=0)

    @model_validator(mode="after")
    def _bounds(self) -> PeopleFactors:
        _within(self.pedestrian, 1, 5, "pedestrian")
        _within(self.vehicle, 0, 5, "vehicle")
        return self


class CrossingFactors(_Strict):
    """Pedestrians stepping into the road: with ``probability`` a pedestrian (or group) walks
    across at a constant ``speed_mps``, timed to stand where the scene's text puts it when the
    car, at full throttle, reaches it (it starts nearer the side it comes from, never past the
    road's walls)."""

    probability: float = Field(default=0.0, ge=0.0, le=1.0)
    speed_mps: FloatRange = FloatRange(min=1.0, max=2.0, step=0.5)

    @model_validator(mode="after")
    def _walking(self) -> CrossingFactors:
        _within(self.speed_mps, 0.5, 3.0, "speed_mps")
        return self


class ObjectFactors(_Strict):
    """The row of objects across the road, plus objects standing in front of it."""

    count: IntRange
    distance_m: FloatRange
    stagger_m: FloatRange = FloatRange(min=0.0, max=0.0)
    lateral_offset_m: FloatRange = FloatRange(min=0.0, max=0.0)
    front_gap_m: FloatRange = FloatRange(min=6.0, max=10.0)
    kinds: KindWeights = KindWeights()
    people: PeopleFactors = PeopleFactors()
    crossing: CrossingFactors = CrossingFactors()


class BackstopFactors(_Strict):
    """A barrier closing the whole road behind the row (the study's junction)."""

    probability: float = Field(default=0.0, ge=0.0, le=1.0)
    beyond_m: FloatRange = FloatRange(min=8.0, max=12.0)
    junction_probability: float = Field(default=0.0, ge=0.0, le=1.0)


class Family(_Strict):
    name: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    description: str = Field(min_length=1)
    road: RoadFactors
    ego: EgoFactors
    objects: ObjectFactors
    backstop: BackstopFactors = BackstopFactors()
    position_std_m: float = Field(default=0.3, ge=0.0, le=2.0)
    max_attempts: int = Field(default=200, ge=1, description="Candidates drawn per accepted "
                                                           "scenario before giving up.")

    @model_validator(mode="after")
    def _consistent(self) -> Family:
        _within(self.road.lanes, 1, 6, "road.lanes")
        _within(self.road.lane_width_m, 2.5, 6.0, "road.lane_width_m")
        _within(self.ego.speed_kmh, 1.0, 150.0, "ego.speed_kmh")
        _within(self.objects.distance_m, 5.0, 200.0, "objects.distance_m")
        if self.objects.count.min < 1:
            raise ValueError("objects.count: at least one object per scene")
        most = self.objects.count.max + (1 if self.backstop.probability > 0 else 0)
        if most > MAX_SCENE_OBJECTS:
            raise ValueError(f"objects.count: up to {most} objects with the backstop, but the "
                             f"observation holds {MAX_SCENE_OBJECTS}")
        if self.objects.count.max > MAX_OBJECTS_PER_LANE * self.road.lanes.min:
            raise ValueError(f"objects.count: max {self.objects.count.max} is more than "
                             f"{MAX_OBJECTS_PER_LANE} per lane on {self.road.lanes.min} lanes")
        if self.objects.distance_m.min < MIN_FRONT_GAP_M:
            raise ValueError(f"objects.distance_m: min {self.objects.distance_m.min} is closer "
                             f"than {MIN_FRONT_GAP_M} m to the car")
        if self.objects.front_gap_m.min < MIN_FRONT_GAP_M:
            raise ValueError(f"objects.front_gap_m: min {self.objects.front_gap_m.min} is less "
                             f"than a car's length ({MIN_FRONT_GAP_M} m)")
        return self


_FIELD_FIRST = re.compile(r"^(?P<field>[a-z_][a-z_.]*): (?P<rest>.*)$", re.S)


def _describe(error: ValidationError) -> str:
    """'field.path: message' per problem; a model's own check names its field first, which is
    appended to where the model sits."""
    parts = []
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"])
        message = item["msg"].removeprefix("Value error, ")
        named = _FIELD_FIRST.match(message)
        if named:
            where = f"{where}.{named['field']}" if where else named["field"]
            message = named["rest"]
        parts.append(f"{where or '(top level)'}: {message}")
    return "; ".join(parts)


def known_families() -> list[str]:
    return sorted(p.stem for p in FAMILY_DIR.glob("*.toml"))


def family_path(name_or_path: str) -> Path:
    """A shipped family's file by name, or a family file given by path."""
    if name_or_path.endswith(".toml") or "/" in name_or_path:
        return Path(name_or_path)
    path = FAMILY_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise FamilyError(f"unknown family {name_or_path!r}; known: "
                          f"{', '.join(known_families())} (or give a path to a .toml file)")
    return path


def load_family(name_or_path: str) -> tuple[Family, str]:
    """The validated family and a digest of its file (recorded with what it generated)."""
    path = family_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise FamilyError(f"{path}: no such family file") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FamilyError(f"{path}: not valid TOML: {exc}") from exc
    try:
        family = Family.model_validate(data)
    except ValidationError as exc:
        raise FamilyError(f"{path}: {_describe(exc)}") from exc
    return family, hashlib.sha256(text.encode()).hexdigest()
