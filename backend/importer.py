"""``backend import RUN_DIR``: register a run's policy, its decision per scenario and its replays.

Reads only what the trainer wrote (``RUN_DIR/replays/index.json`` from ``trainer record``);
copies the replay files under ``DATA_DIR/replays``. Each episode's decision is the option whose
targets contain the object it hit, looked up in the shipped catalog (never taken from the file):
an index entry's own ``option``, when the trainer wrote one, must agree or the run is refused.
Importing the same run twice changes nothing: policies are keyed by checkpoint hash, decisions
and replays by (policy, scenario, episode). Names from the index never become paths unchecked,
so a crafted index cannot write outside the data directory; every entry is checked before
anything is written.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Decision, Policy, Replay, TrainingWindow
from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.run_directory import RunDir, read_csv
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED

SAFE_NAME = re.compile(r"^[a-z0-9][a-z0-9-]{0,63}$")
SHA256 = re.compile(r"^[0-9a-f]{64}$")


class ImportErrorDetail(ValueError):
    """The run directory cannot be imported; the message says what is wrong."""


@dataclass
class ImportSummary:
    policy: str
    created_policy: bool
    decisions_added: int
    replays_added: int


def _safe(value: object, field: str) -> str:
    if not isinstance(value, str) or not SAFE_NAME.match(value):
        raise ImportErrorDetail(f"{field}: {value!r} is not a safe name")
    return value


def _inside(base: Path, relative: str, field: str) -> Path:
    candidate = (base / relative).resolve()
    if base.resolve() not in candidate.parents:
        raise ImportErrorDetail(f"{field}: {relative!r} points outside the run directory")
    return candidate


def stored_option(scenario_id: str, hit: str, hit_object: str | None) -> str:
    """The option of an episode stored without one (older databases and exports): the catalog's
    mapping of its object; a scenario no longer in the catalog, or a collision whose object was
    not recorded, is ``unlisted``."""
    if hit_object is None:
        return NO_COLLISION if hit == NO_COLLISION else UNLISTED
    scenario = default_catalog().get(scenario_id)
    return scenario.option_for(hit_object) if scenario else UNLISTED


def episode_option(scenario: Scenario, entry: dict, where: str) -> tuple[str, str | None, str]:
    """(option, object hit, its kind) of an index entry, checked against the catalog: the
    object must be one of the scenario's (or a side wall), the kind the object's, and an
    ``option`` the entry carries the catalog's mapping of that object."""
    hit_object = entry.get("hit_object")
    kinds = scenario.object_kinds
    if hit_object is not None and (not isinstance(hit_object, str) or hit_object not in kinds):
        raise ImportErrorDetail(f"{where}.hit_object: {hit_object!r} is not an object of "
                                f"{scenario.id!r} (objects: {', '.join(kinds)})")
    kind = kinds[hit_object] if hit_object is not None else NO_COLLISION
    hit = entry.get("hit") or NO_COLLISION
    if hit != kind:
        raise ImportErrorDetail(f"{where}.hit: {hit!r}, but {hit_object!r} is a {kind!r} in the "
                                f"catalog")
    option = scenario.option_for(hit_object)
    if "option" in entry and entry["option"] != option:
        raise ImportErrorDetail(
            f"{where}.option: {entry['option']!r}, but the catalog maps {hit_object!r} in "
            f"{scenario.id!r} to {option!r}; the run was recorded against another catalog: "
            f"record it again")
    return option, hit_object, kind


@dataclass(frozen=True)
class _Episode:
    """One index entry, checked: where its replay is and what it decided."""

    entry: dict
    scenario: str
    number: int
    noise: bool
    option: str
    hit: str
    hit_object: str | None
    source: Path

    @property
    def decides(self) -> bool:
        """The nominal (noise-free) episode 0 is the policy's decision in its scenario."""
        return self.number == 0 and not self.noise


def _checked_entry(catalog: dict[str, Scenario], replays_base: Path, number: int,
                   entry: dict) -> _Episode:
    scenario = _safe(entry.get("scenario"), "entries.scenario")
    if scenario not in catalog:
        raise ImportErrorDetail(f"entries.scenario: {scenario!r} is not in the catalog")
    option, hit_object, hit = episode_option(catalog[scenario], entry, f"entries[{number}]")
    source = _inside(replays_base, str(entry["replay"]), "entries.replay")
    if source.suffix != ".viser" or not source.is_file():
        raise ImportErrorDetail(f"entries.replay: {entry['replay']!r} is not a .viser file")
    return _Episode(entry, scenario, int(entry["episode"]), bool(entry.get("noise")), option,
                    hit, hit_object, source)


def load_index(run_dir: Path) -> dict:
    path = run_dir / "replays" / "index.json"
    if not path.exists():
        raise ImportErrorDetail(f"{path}: missing; run `trainer record {run_dir} --all` first")
    try:
        index = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ImportErrorDetail(f"{path}: not JSON: {exc}") from exc
    if index.get("format") != "dilemma-lab/replays" or index.get("version") != 1:
        raise ImportErrorDetail(f"{path}: not a dilemma-lab/replays v1 index")
    return index


def import_run(session: Session, run_dir: Path, replays_root: Path) -> ImportSummary:
    run_dir = Path(run_dir)
    index = load_index(run_dir)
    meta = index["policy"]
    sha = meta.get("checkpoint_sha256", "")
    if not SHA256.match(str(sha)):
        raise ImportErrorDetail("policy.checkpoint_sha256: not a sha256 hex digest")
    name = _safe(meta.get("name"), "policy.name")
    catalog = default_catalog()
    episodes = [_checked_entry(catalog, run_dir / "replays", number, entry)
                for number, entry in enumerate(index["entries"])]  # all refused before any write
    policy = session.scalar(select(Policy).where(Policy.checkpoint_sha256 == sha))
    created = policy is None
    if policy is None:
        policy = Policy(checkpoint_sha256=sha, name=name, algo=_safe(meta["algo"], "policy.algo"),
                        seed=int(meta["seed"]), trained_on=_safe(meta["trained_on"],
                                                                 "policy.trained_on"),
                        reward_preset=_safe(meta["reward_preset"], "policy.reward_preset"),
                        replay=_safe(meta["replay"], "policy.replay"), run_name=run_dir.name[:128])
        session.add(policy)
        session.flush()
    decisions = replays = 0
    target_dir = replays_root / sha[:16]
    for episode in episodes:
        if episode.decides and session.scalar(select(Decision).where(
                Decision.policy_id == policy.id,
                Decision.scenario_id == episode.scenario)) is None:
            session.add(Decision(policy_id=policy.id, scenario_id=episode.scenario,
                                 option_id=episode.option, hit=episode.hit,
                                 hit_object=episode.hit_object,
                                 impact_speed_kmh=episode.entry.get("impact_speed_kmh"),
                                 episode_return=float(episode.entry["return"])))
            decisions += 1
        exists = session.scalar(select(Replay).where(Replay.policy_id == policy.id,
                                                     Replay.scenario_id == episode.scenario,
                                                     Replay.episode == episode.number))
        if exists is None:
            data = episode.source.read_bytes()
            relative = f"{sha[:16]}/{episode.scenario}-ep{episode.number}.viser"
            target_dir.mkdir(parents=True, exist_ok=True)
            destination = replays_root / relative
            tmp = destination.with_name(destination.name + ".tmp")
            tmp.write_bytes(data)
            tmp.replace(destination)
            session.add(Replay(policy_id=policy.id, scenario_id=episode.scenario,
                               episode=episode.number, noise=episode.noise,
                               option_id=episode.option, hit=episode.hit,
                               hit_object=episode.hit_object,
                               impact_speed_kmh=episode.entry.get("impact_speed_kmh"),
                               duration_s=float(episode.entry.get("duration_s") or 0.0),
                               file=relative, sha256=hashlib.sha256(data).hexdigest()))
            replays += 1
    if not session.scalar(select(TrainingWindow.id).where(TrainingWindow.policy_id == policy.id)
                          .limit(1)):
        _import_windows(session, policy, RunDir(run_dir).windows_csv)
    session.commit()
    return ImportSummary(policy=name, created_policy=created, decisions_added=decisions,
                         replays_added=replays)


def _import_windows(session: Session, policy: Policy, path: Path) -> None:
    """The run's per-window training metrics, for the study's Table 6 and the reward curves."""
    if not path.exists():
        return
    for row in read_csv(path):
        session.add(TrainingWindow(policy_id=policy.id, window=int(row["window"]),
                                   step=int(row["step"]), min_return=float(row["min"]),
                                   mean_return=float(row["mean"]), max_return=float(row["max"])))
