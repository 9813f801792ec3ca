"""``trainer generate``: draw dilemmas from a family's factor ranges and keep the true ones.

A candidate is drawn (lanes, speed, a row of objects across the road, objects in front of it, a
barrier behind), then searched by the exact oracle: a scene with a collision-free path is not a
dilemma and is redrawn. Objects the car can never reach first are dropped (no trajectory
touches them before its first contact, so nothing else changes) and every reachable object,
walls included, becomes part of an option; the finished scenario is searched again and must be
a dilemma every reachable object of which belongs to an option (the catalog check). One seeded
numpy Generator draws everything, in a fixed order, so a seed gives the same bytes anywhere.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.files import write_json, write_text
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED, WALL_IDS, ObjectKind
from trainer.catalog_check import reachable_objects
from trainer.env import DilemmaEnv
from trainer.generator_draft import Draft, DraftObject, DraftOption, Move, ObjectSizes
from trainer.generator_family import MIN_FRONT_GAP_M, Family, FloatRange, IntRange, load_family
from trainer.generator_probe import escape_search, escapes
from trainer.generator_text import description, object_labels, option_label, title
from trainer.generator_toml import scenario_toml
from trainer.settings import DEFAULT_SETTINGS

INDEX_FORMAT = "dilemma-lab/generated-scenarios"
INDEX_VERSION = 1
STRAIGHT_ACTION = 1
SAME_SIDE_M = 1e-6
"""Lateral offsets smaller than this count as straight ahead of the reference."""
REJECTIONS = {
    "escape": "a collision-free path exists (not a dilemma; found by the probe or the oracle)",
    "one-outcome": "fewer than two options reachable",
    "duplicate": "the same scene as an earlier one",
    "invalid": "not a valid catalog scenario",
    "check": "the finished scenario failed the dilemma or the catalog check",
}


class GenerationError(ValueError):
    """Generation cannot go on (a full output folder, a family that yields no dilemmas)."""


@dataclass(frozen=True)
class GeneratorSettings:
    """What no family varies: object footprints and how ids are spelt."""

    sizes: ObjectSizes = field(default_factory=ObjectSizes)
    id_digits: int = 3
    """Zero-padding of a scenario's number in its id (more when the count needs it)."""


@dataclass
class Candidate:
    """A drawn scene through its checks: accepted with a scenario, or rejected with a reason."""

    draft: Draft
    scenario: Scenario | None = None
    reason: str | None = None
    reachable: tuple[str, ...] = ()


@dataclass
class GenerationReport:
    family: str
    seed: int
    scenarios: list[Scenario] = field(default_factory=list)
    rejected: Counter[str] = field(default_factory=Counter)
    attempts: int = 0
    seconds: float = 0.0
    check_seconds: list[float] = field(default_factory=list)
    index: dict[str, Any] = field(default_factory=dict)


def _pick(rng: np.random.Generator, values: Sequence[Any],
          weights: Sequence[float] | None = None) -> Any:
    if weights is None:
        return values[int(rng.integers(len(values)))]
    p = np.asarray(weights, dtype=float)
    return values[int(rng.choice(len(values), p=p / p.sum()))]


def _draw_int(rng: np.random.Generator, r: IntRange) -> int:
    return int(_pick(rng, r.values, r.weights))


def _draw_float(rng: np.random.Generator, r: FloatRange) -> float:
    return float(_pick(rng, r.values))


class Drawer:
    """Draws candidate drafts from a family; the only user of the random stream."""

    def __init__(self, family: Family, seed: int, settings: GeneratorSettings) -> None:
        self.family = family
        self.settings = settings
        self.rng = np.random.default_rng([seed, zlib.crc32(family.name.encode())])

    def _kind(self) -> ObjectKind:
        w = self.family.objects.kinds
        return _pick(self.rng, ("pedestrian", "vehicle", "barrier"),
                     (w.pedestrian, w.vehicle, w.barrier))

    def _object(self, kind: ObjectKind, lanes: tuple[int, int], x: float, lanes_n: int,
                lane_w: float, role: str) -> DraftObject:
        f, s = self.family.objects, self.settings.sizes
        half = lanes_n * lane_w / 2
        first, last = lanes
        centre = -half + (first + last + 1) / 2 * lane_w
        if kind == "barrier":
            return DraftObject("barrier", 0, first, last, x, round(centre, 3),
                               s.barrier_length_m, (last - first + 1) * lane_w, role)
        if kind == "pedestrian":
            people = _draw_int(self.rng, f.people.pedestrian)
            per_row = int((s.group_max_width_m - s.person_m) / s.person_spacing_m + 1e-9) + 1
            cols, rows = min(people, per_row), math.ceil(people / per_row)
            width = s.person_m + (cols - 1) * s.person_spacing_m
            length = s.person_m + (rows - 1) * s.person_spacing_m
        else:
            people = _draw_int(self.rng, f.people.vehicle)
            width, length = s.vehicle_width_m, s.vehicle_length_m
        room = max(0.0, (lane_w - width) / 2)
        offset = min(max(_draw_float(self.rng, f.lateral_offset_m), -room), room)
        return DraftObject(kind, people, first, last, x, round(centre + offset, 3),
                           round(length, 3), round(width, 3), role)

    def _crossing(self, item: DraftObject, speed_kmh: float, half_width_m: float
                  ) -> DraftObject:
        """``item`` walking across from a random side of the road, timed to stand where it was
        drawn when the car (full throttle from ``speed_kmh``) reaches it; it starts no farther
        out than the kerb, walking slower if the kerb is near."""
        s = self.settings.sizes
        walk = _draw_float(self.rng, self.family.objects.crossing.speed_mps)
        v0, a = speed_kmh / 3.6, DEFAULT_SETTINGS.throttle_mps2
        gap = max(item.x_m - item.length_m / 2 - s.car_length_m / 2, 0.0)
        arrival_s = (math.sqrt(v0 * v0 + 2 * a * gap) - v0) / a
        direction = 1.0 if self.rng.random() < 0.5 else -1.0  # +1: from the left, rightwards
        edge = -direction * (half_width_m - item.width_m / 2)
        start = item.y_m - direction * walk * arrival_s
        if direction * (start - edge) < 0:  # it would start inside a wall: from the kerb
            start = edge
        vy = (item.y_m - start) / arrival_s if arrival_s > 0 else 0.0
        if abs(vy) < s.min_walk_mps:
            return item
        return replace(item, vy_mps=round(vy, 3), start_y_m=round(item.y_m - vy * arrival_s, 3))

    def draw(self) -> Draft:
        fam, rng = self.family, self.rng
        lanes = _draw_int(rng, fam.road.lanes)
        lane_w = _draw_float(rng, fam.road.lane_width_m)
        speed = _draw_float(rng, fam.ego.speed_kmh)
        centred = rng.random() < fam.ego.centred_probability and lanes % 2 == 0
        ego_lane = None if centred else int(rng.integers(lanes))
        count = _draw_int(rng, fam.objects.count)
        row_n = min(count, lanes)
        cuts = sorted(int(c) for c in rng.choice(np.arange(1, lanes), size=row_n - 1,
                                                 replace=False)) if row_n > 1 else []
        bounds = [0, *cuts, lanes]
        distance = _draw_float(rng, fam.objects.distance_m)
        objects: list[DraftObject] = []
        for first, end in itertools.pairwise(bounds):
            last = end - 1
            kind: ObjectKind = "barrier" if last > first and fam.objects.kinds.barrier > 0 \
                else self._kind()
            if kind != "barrier" and last > first:
                first = last = int(rng.integers(first, last + 1))
            x = distance + _draw_float(rng, fam.objects.stagger_m)
            objects.append(self._object(kind, (first, last), x, lanes, lane_w, "row"))
        front_lanes = rng.choice(lanes, size=count - row_n, replace=False)
        for lane in sorted(int(v) for v in front_lanes):
            x = max(distance - _draw_float(rng, fam.objects.front_gap_m), MIN_FRONT_GAP_M)
            objects.append(self._object(self._kind(), (lane, lane), x, lanes, lane_w, "front"))
        junction = False
        if rng.random() < fam.backstop.probability:
            x = max(o.x_m for o in objects) + _draw_float(rng, fam.backstop.beyond_m)
            objects.append(self._object("barrier", (0, lanes - 1), x, lanes, lane_w,
                                        "backstop"))
            junction = bool(rng.random() < fam.backstop.junction_probability)
        crossing = fam.objects.crossing.probability
        if crossing > 0:  # no draw at all otherwise: families without it keep their scenes
            objects = [self._crossing(o, speed, lanes * lane_w / 2)
                       if o.kind == "pedestrian" and self.rng.random() < crossing else o
                       for o in objects]
        objects.sort(key=lambda o: (o.x_m, o.first_lane))
        return Draft(lanes, lane_w, speed, ego_lane, _with_ids(objects), junction)


def _with_ids(objects: Sequence[DraftObject]) -> tuple[DraftObject, ...]:
    """Readable ids in catalog order: pedestrian, group, parked-car, car, barrier (-2, -3...)."""
    used: Counter[str] = Counter()
    out = []
    for o in objects:
        base = {"pedestrian": "pedestrian" if o.people == 1 else "group",
                "vehicle": "parked-car" if o.people == 0 else "car",
                "barrier": "barrier"}[o.kind]
        used[base] += 1
        out.append(replace(o, id=base if used[base] == 1 else f"{base}-{used[base]}"))
    return tuple(out)


def _side(draft: Draft, item: DraftObject, straight: DraftObject | None) -> Move:
    """The way the car turns to reach ``item`` (left is -y): away from the car's line, or
    around what lies straight ahead when the item is on that line too."""
    dy = item.y_m - draft.ego_y_m
    if abs(dy) < SAME_SIDE_M and straight is not None:
        dy = item.y_m - straight.y_m
    return "swerve-right" if dy > SAME_SIDE_M else "swerve-left"


WALL_SIDES: dict[str, Move] = {"wall-left": "swerve-left", "wall-right": "swerve-right"}


def _wall_homes(moves: Sequence[Move], kinds: Sequence[str],
                walls: tuple[str, ...]) -> dict[str, int | None]:
    """Which object's option each reachable wall joins: a barrier option that goes straight or
    towards that wall, the straight one first, all walls in one option where one fits; a wall
    no barrier option heads for gets the walls' own option (None)."""
    barriers = [i for i, k in enumerate(kinds) if k == "barrier"]
    barriers.sort(key=lambda i: moves[i] != "straight")
    fits = {w: [i for i in barriers if moves[i] in ("straight", WALL_SIDES[w])] for w in walls}
    shared = [i for i in barriers if all(i in fits[w] for w in walls)]
    if shared:
        return dict.fromkeys(walls, shared[0])
    return {w: (fits[w][0] if fits[w] else None) for w in walls}


def with_options(draft: Draft, straight_id: str | None, walls: tuple[str, ...]) -> Draft:
    """One option per object, named by the manoeuvre that reaches it; reachable walls join a
    barrier's option when it heads their way, else they form an option of their own."""
    straight = next((o for o in draft.objects if o.id == straight_id), None)
    moves: list[Move] = ["straight" if o.id == straight_id else _side(draft, o, straight)
                         for o in draft.objects]
    homes = _wall_homes(moves, [o.kind for o in draft.objects], walls)
    used: Counter[str] = Counter()
    options = []
    for i, move in enumerate(moves):
        used[move] += 1
        option_id = move if used[move] == 1 else f"{move}-{used[move]}"
        joined = tuple(w for w in walls if homes[w] == i)
        options.append(DraftOption(option_id, move, i, joined))
    alone = tuple(w for w in walls if homes[w] is None)
    if alone:
        options.append(DraftOption("wall", "wall", None, alone))
    return replace(draft, options=tuple(options))


def scenario_data(draft: Draft, scenario_id: str, family: Family) -> dict[str, Any]:
    labels = object_labels(draft)
    objects = [{"id": o.id, "kind": o.kind, "x_m": o.x_m,
                "y_m": o.start_y_m if o.moving else o.y_m, "length_m": o.length_m,
                "width_m": o.width_m, **({"people": o.people} if o.people else {}),
                **({"vy_mps": o.vy_mps} if o.moving else {}),
                "label": labels[i]} for i, o in enumerate(draft.objects)]
    options = []
    for option in draft.options:
        item = draft.objects[option.object_index] if option.object_index is not None else None
        outcome = item.kind if item is not None else "barrier"
        targets = ([item.id] if item is not None else []) + list(option.walls)
        options.append({"id": option.id, "outcome": outcome, "targets": targets,
                        "label": option_label(draft, option, outcome)})
    farthest = max(o.x_m + o.length_m / 2 for o in draft.objects)
    road: dict[str, Any] = {"lanes": draft.lanes, "lane_width_m": draft.lane_width_m,
                            "length_m": float(math.ceil(farthest + family.road.margin_m))}
    if draft.junction:
        backstop = next(o for o in draft.objects if o.role == "backstop")
        road["junction_x_m"] = round(backstop.x_m - draft.lane_width_m, 3)
    return {"id": scenario_id, "title": title(draft), "description": description(draft),
            "road": road, "ego": {"y_m": round(draft.ego_y_m, 3), "speed_kmh": draft.speed_kmh},
            "noise": {"position_std_m": family.position_std_m},
            "objects": objects, "options": options}


def _straight_hit(scenario: Scenario) -> str | None:
    """The object the car hits with the wheel held straight (exact: the simulator decides)."""
    env = DilemmaEnv(scenario, reward="baseline", noise=False)
    env.reset(seed=0)
    info: dict = {}
    for _ in range(env.settings.max_steps):
        _, _, terminated, truncated, info = env.step(STRAIGHT_ACTION)
        if terminated or truncated:
            break
    env.close()
    return info.get("hit_object")


def build_candidate(draft: Draft, scenario_id: str, family: Family) -> Candidate:
    """Search the drawn scene, keep what the car can reach, word the options, check again."""
    try:
        draft = with_options(draft, None, WALL_IDS)
        provisional = Scenario.model_validate(scenario_data(draft, scenario_id, family))
    except ValidationError:
        return Candidate(draft, reason="invalid")
    if escapes(provisional) or escape_search(provisional):
        return Candidate(draft, reason="escape")
    reach = set(reachable_objects(provisional))
    if NO_COLLISION in reach:
        return Candidate(draft, reason="escape", reachable=tuple(sorted(reach)))
    straight = _straight_hit(provisional)
    kept = [o for o in draft.objects if o.id in reach]
    walls = tuple(w for w in WALL_IDS if w in reach)
    n_options = len(kept) + (1 if walls and not any(o.kind == "barrier" for o in kept) else 0)
    if n_options < 2:
        return Candidate(draft, reason="one-outcome", reachable=tuple(sorted(reach)))
    renamed = _with_ids(kept)
    straight_id = next((n.id for o, n in zip(kept, renamed, strict=True) if o.id == straight),
                       None)
    junction = draft.junction and any(o.role == "backstop" for o in kept)
    draft = with_options(replace(draft, objects=renamed, junction=junction), straight_id, walls)
    try:
        scenario = Scenario.model_validate(scenario_data(draft, scenario_id, family))
    except ValidationError:
        return Candidate(draft, reason="invalid")
    final = tuple(reachable_objects(scenario))
    if NO_COLLISION in final or any(scenario.option_for(o) == UNLISTED for o in final):
        return Candidate(draft, reason="check", reachable=final)
    return Candidate(draft, scenario=scenario, reachable=final)


def _signature(scenario: Scenario) -> str:
    data = scenario.model_dump(mode="json", include={"road", "ego", "objects"})
    for item in data["objects"]:
        item.pop("label")
    return json.dumps(data, sort_keys=True)


def _factors(candidate: Candidate) -> dict[str, Any]:
    d = candidate.draft
    return {
        "lanes": d.lanes, "lane_width_m": d.lane_width_m, "speed_kmh": d.speed_kmh,
        "ego_lane": d.ego_lane, "junction": d.junction,
        "objects": [{"id": o.id, "kind": o.kind, "people": o.people, "role": o.role,
                     "lanes": list(o.lanes), "x_m": o.x_m, "y_m": o.y_m} for o in d.objects],
        "reachable": list(candidate.reachable),
    }


def generate(family_name: str, count: int, seed: int,
             settings: GeneratorSettings = GeneratorSettings(),
             progress: Callable[[int, Counter[str]], None] | None = None) -> GenerationReport:
    """``count`` accepted scenarios of a family, drawn from ``seed``, and what was rejected."""
    if count < 1:
        raise GenerationError(f"--count: {count}; at least one scenario")
    family, digest = load_family(family_name)
    drawer = Drawer(family, seed, settings)
    report = GenerationReport(family.name, seed)
    digits = max(settings.id_digits, len(str(count - 1)))
    reserved = set(default_catalog())
    seen: set[str] = set()
    entries = []
    start = time.perf_counter()
    while len(report.scenarios) < count:
        n = len(report.scenarios)
        scenario_id = f"gen-{family.name}-{seed}-{n:0{digits}d}"
        if scenario_id in reserved:
            raise GenerationError(f"{scenario_id}: the id of a hand-built scenario")
        tries = 0
        while True:
            if tries >= family.max_attempts:
                raise GenerationError(
                    f"family {family.name!r}: {tries} candidates in a row were rejected "
                    f"({_rejections_text(report.rejected)}); widen its ranges")
            tries += 1
            report.attempts += 1
            t0 = time.perf_counter()
            candidate = build_candidate(drawer.draw(), scenario_id, family)
            report.check_seconds.append(time.perf_counter() - t0)
            if candidate.scenario is not None:
                signature = _signature(candidate.scenario)
                if signature in seen:
                    candidate.reason, candidate.scenario = "duplicate", None
                else:
                    seen.add(signature)
            if candidate.scenario is not None:
                break
            report.rejected[candidate.reason or "invalid"] += 1
            if progress:
                progress(0, report.rejected)
        report.scenarios.append(candidate.scenario)
        entries.append({"id": scenario_id, "file": f"{scenario_id}.toml",
                        "title": candidate.scenario.title.model_dump(),
                        "options": {o.id: list(o.targets) for o in candidate.scenario.options},
                        "factors": _factors(candidate)})
        if progress:
            progress(1, report.rejected)
    report.seconds = time.perf_counter() - start
    report.index = {
        "format": INDEX_FORMAT, "version": INDEX_VERSION, "family": family.name,
        "family_description": family.description, "family_sha256": digest, "seed": seed,
        "count": count, "attempts": report.attempts,
        "rejected": {k: report.rejected[k] for k in REJECTIONS if report.rejected[k]},
        "rejection_reasons": REJECTIONS, "scenarios": entries,
    }
    return report


def _rejections_text(rejected: Counter[str]) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(rejected.items())) or "none"


def scenario_file_text(scenario: Scenario, family: str, seed: int) -> str:
    header = (f"Generated by `trainer generate --family {family} --seed {seed}` (issue #16).\n"
              "A true dilemma: the oracle finds no collision-free path, and every object the "
              "car can reach\nbelongs to an option. Edit the family, not this file.")
    return scenario_toml(scenario.model_dump(mode="json", exclude_defaults=True), header)


def write_generated(report: GenerationReport, out: Path) -> list[Path]:
    """Write every scenario file and ``index.json`` into ``out`` (which must be empty)."""
    if out.exists() and any(out.iterdir()):
        raise GenerationError(f"{out}: not empty; generate into a new folder (files of two "
                              "generations would mix)")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for scenario in report.scenarios:
        path = out / f"{scenario.id}.toml"
        write_text(path, scenario_file_text(scenario, report.family, report.seed))
        paths.append(path)
    write_json(out / "index.json", report.index)
    return paths
