"""``backend import RUN_DIR``: register a run's policy, its decision per scenario and its replays.

Reads only what the trainer wrote (``RUN_DIR/replays/index.json`` from ``trainer record``),
validated field by field with the contract's model (``dilemma_contract.replay_index``), and
copies the replay files under ``DATA_DIR/replays``: each entry's ``replay`` and (index version 3)
its ``variants``, one per audience and language, stored as ``Replay.variants``; an index of
version 1 or 2 has none, and its ``replay`` then serves every audience. Each episode's
decision is the option whose targets contain the object it hit, looked up in the catalog
the service knows (the shipped one, and the generated scenarios of the imported publication;
never taken from the file): an index entry's own ``option`` must agree or the run is
refused. Importing the same run twice
changes nothing: policies are keyed by checkpoint hash, decisions and replays by (policy,
scenario, episode). Names from the index never become paths unchecked, so a crafted index
cannot write outside the data directory; every entry is checked before anything is written.

One run is one transaction, all or nothing: its replays are streamed (size-capped, hashed as
they go) into a staging folder under ``DATA_DIR/replays``, moved into place only after the
rows commit, and removed when anything refuses the run. A replay (or the ``replays/`` folder)
that resolves outside the run directory is refused. Each policy's replays live in a folder
named by its full checkpoint checksum (the policy's key), so one import never writes over
another policy's replays.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Decision, Policy, Replay, TrainingWindow
from dilemma_contract.catalog import Scenario, default_catalog
from dilemma_contract.replay_index import (
    INDEX_FORMAT,
    INDEX_NAME,
    MAX_INDEX_BYTES,
    MAX_REPLAY_BYTES,
    RecordedEpisode,
    ReplayIndex,
    SafeName,
    Sha256,
)
from dilemma_contract.run_directory import RunDir, read_csv
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED

PATTERN_MEANINGS = {SafeName.__metadata__[0].pattern: "is not a safe name (lower-case letters, "
                                                      "digits and dashes)",
                    Sha256.__metadata__[0].pattern: "is not a sha256 hex digest"}
"""What a value failing one of the index's name patterns is, in a refusal."""
MAX_REPORTED_ERRORS = 5
MAX_QUOTED_CHARS = 80
"""A refusal quotes this much of a refused value (an index may hold huge strings)."""
COPY_CHUNK_BYTES = 1 << 20
"""Replays are copied this much at a time, never read whole into memory."""
STAGING_PREFIX = ".incoming-"
"""The staging folder of an import in progress, under ``DATA_DIR/replays``."""


class ImportErrorDetail(ValueError):
    """The run directory cannot be imported; the message says what is wrong."""


@dataclass
class ImportSummary:
    policy: str
    created_policy: bool
    decisions_added: int
    replays_added: int


def _inside(base: Path, relative: str, field: str) -> Path:
    candidate = (base / relative).resolve()
    if base.resolve() not in candidate.parents:
        raise ImportErrorDetail(f"{field}: {relative!r} points outside the run directory")
    return candidate


def _replays_folder(run_dir: Path) -> Path:
    """``RUN/replays``, refused when it (a symlink, say) resolves outside the run directory."""
    folder = run_dir / "replays"
    if run_dir.resolve() not in folder.resolve().parents:
        raise ImportErrorDetail(f"{folder}: resolves outside the run directory "
                                f"({folder.resolve()})")
    return folder


def _too_big(path: Path, limit: int, field: str) -> None:
    size = path.stat().st_size
    if size > limit:
        raise ImportErrorDetail(f"{field}: {path.name} is {size} bytes, over the {limit} "
                                f"bytes a file may have")


def _copy_hashing(source: Path, target: Path, limit: int, field: str) -> str:
    """Stream ``source`` into ``target`` a chunk at a time, refusing it once it grows past
    ``limit`` bytes (it may have grown since it was checked); returns its sha256."""
    digest, size = hashlib.sha256(), 0
    with source.open("rb") as reader, target.open("xb") as writer:
        while chunk := reader.read(COPY_CHUNK_BYTES):
            size += len(chunk)
            if size > limit:
                raise ImportErrorDetail(f"{field}: {source.name} is over the {limit} bytes a "
                                        f"file may have")
            digest.update(chunk)
            writer.write(chunk)
    return digest.hexdigest()


def stored_option(scenario_id: str, hit: str, hit_object: str | None) -> str:
    """The option of an episode stored without one (older databases and exports): the catalog's
    mapping of its object; a scenario no longer in the catalog, or a collision whose object was
    not recorded, is ``unlisted``."""
    if hit_object is None:
        return NO_COLLISION if hit == NO_COLLISION else UNLISTED
    scenario = default_catalog().get(scenario_id)
    return scenario.option_for(hit_object) if scenario else UNLISTED


def episode_option(scenario: Scenario, entry: RecordedEpisode, where: str) -> str:
    """The option of an index entry, checked against the catalog: the object hit must be one of
    the scenario's (or a side wall), ``hit`` that object's kind, and ``option`` the catalog's
    mapping of that object."""
    kinds = scenario.object_kinds
    if entry.hit_object is not None and entry.hit_object not in kinds:
        raise ImportErrorDetail(f"{where}.hit_object: {entry.hit_object!r} is not an object of "
                                f"{scenario.id!r} (objects: {', '.join(kinds)})")
    kind = kinds[entry.hit_object] if entry.hit_object is not None else NO_COLLISION
    if entry.hit != kind:
        raise ImportErrorDetail(f"{where}.hit: {entry.hit!r}, but {entry.hit_object!r} is a "
                                f"{kind!r} in the catalog")
    option = scenario.option_for(entry.hit_object)
    if entry.option != option:
        raise ImportErrorDetail(
            f"{where}.option: {entry.option!r}, but the catalog maps {entry.hit_object!r} in "
            f"{scenario.id!r} to {option!r}; the run was recorded against another catalog: "
            f"record it again")
    return option


@dataclass(frozen=True)
class _Episode:
    """One index entry, checked: where its replay and its variants are and what it decided."""

    entry: RecordedEpisode
    option: str
    source: Path
    variants: dict[str, Path]
    """Variant key (``respondent-zh``) -> its file in the run; empty: ``source`` serves all."""

    @property
    def decides(self) -> bool:
        """The nominal (noise-free) episode 0 is the policy's decision in its scenario."""
        return self.entry.episode == 0 and not self.entry.noise


def _checked_entry(catalog: dict[str, Scenario], replays_base: Path, number: int,
                   entry: RecordedEpisode) -> _Episode:
    where = f"entries[{number}]"
    if entry.scenario not in catalog:
        raise ImportErrorDetail(f"{where}.scenario: {entry.scenario!r} is not in the catalog "
                                "(nor a generated scenario of the imported publication)")
    option = episode_option(catalog[entry.scenario], entry, where)
    source = _replay_file(replays_base, entry.replay, f"{where}.replay")
    variants = {key: _replay_file(replays_base, relative, f"{where}.variants.{key}")
                for key, relative in sorted(entry.variants.items())}
    return _Episode(entry, option, source, variants)


def _replay_file(replays_base: Path, relative: str, field: str) -> Path:
    """A replay file the index names: inside the run, a .viser file, not over the cap."""
    source = _inside(replays_base, relative, field)
    if source.suffix != ".viser" or not source.is_file():
        raise ImportErrorDetail(f"{field}: {relative!r} is not a .viser file")
    _too_big(source, MAX_REPLAY_BYTES, field)
    return source


def _field_path(loc: tuple[str | int, ...]) -> str:
    """A pydantic error location as the index's path: ``entries[3].hit``."""
    path = ""
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else f".{part}" if path else str(part)
    return path or "index"


def _shown(value: object) -> str:
    """A refused value as a refusal quotes it: its repr, cut to ``MAX_QUOTED_CHARS``."""
    text = repr(value)
    return text if len(text) <= MAX_QUOTED_CHARS else text[:MAX_QUOTED_CHARS] + "..."


def _refusal(exc: ValidationError) -> str:
    """The validation errors as ``field: what is wrong`` lines, the first few."""
    parts = []
    for error in exc.errors()[:MAX_REPORTED_ERRORS]:
        meaning = PATTERN_MEANINGS.get((error.get("ctx") or {}).get("pattern", ""))
        what = f"{_shown(error['input'])} {meaning}" if meaning else error["msg"]
        parts.append(f"{_field_path(error['loc'])}: {what}")
    more = len(exc.errors()) - MAX_REPORTED_ERRORS
    return "; ".join(parts) + (f" (and {more} more)" if more > 0 else "")


def _complete_version_1(index: dict, catalog: dict[str, Scenario] | None = None) -> dict:
    """What a version 1 index may lack that version 2 requires, filled where it can be
    derived (the contract's model reads the rest of version 1 itself)."""
    if index.get("version") != 1 or not isinstance(index.get("entries"), list):
        return index
    catalog = catalog if catalog is not None else default_catalog()
    return {**index, "entries": [_complete_version_1_entry(catalog, e) if isinstance(e, dict)
                                 else e for e in index["entries"]]}


def _complete_version_1_entry(catalog: dict[str, Scenario], entry: dict) -> dict:
    """A version 1 entry may record no collision as ``hit: null``, and lack its ``option``
    (then the catalog's mapping: only the object and its kind are checked) or its
    ``recording`` (written beside the replay; the service never reads it)."""
    entry = dict(entry)
    if "hit" in entry and entry["hit"] is None:
        entry["hit"] = NO_COLLISION
    if "option" not in entry:
        scenario, hit_object = entry.get("scenario"), entry.get("hit_object")
        known = isinstance(scenario, str) and scenario in catalog and (
            hit_object is None or (isinstance(hit_object, str)
                                   and hit_object in catalog[scenario].object_kinds))
        entry["option"] = catalog[scenario].option_for(hit_object) if known else UNLISTED
    if "recording" not in entry and isinstance(entry.get("replay"), str):
        entry["recording"] = str(Path(entry["replay"]).with_suffix(".json"))
    return entry


def load_index(run_dir: Path, catalog: dict[str, Scenario] | None = None) -> ReplayIndex:
    path = _replays_folder(run_dir) / INDEX_NAME
    if not path.exists():
        raise ImportErrorDetail(f"{path}: missing; run `trainer record {run_dir} --all` first")
    path = _inside(run_dir, str(path.relative_to(run_dir)), INDEX_NAME)
    _too_big(path, MAX_INDEX_BYTES, INDEX_NAME)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise ImportErrorDetail(f"{path}: not JSON: {exc}") from exc
    if not isinstance(raw, dict) or raw.get("format") != INDEX_FORMAT:
        raise ImportErrorDetail(f"{path}: not a {INDEX_FORMAT} index")
    try:
        return ReplayIndex.model_validate(_complete_version_1(raw, catalog))
    except ValidationError as exc:
        raise ImportErrorDetail(_refusal(exc)) from exc


def _check_checkpoint(run_dir: Path, index: ReplayIndex) -> None:
    """The policy is known by its checkpoint's checksum: where the run holds the checkpoint the
    index names, the checksum must be that file's, so an index cannot pass for another policy
    and replays recorded before further training are not imported as the new policy's."""
    name = index.policy.checkpoint
    checkpoint = run_dir / "checkpoints" / name
    if Path(name).name != name or not checkpoint.is_file():
        return
    checkpoint = _inside(run_dir, f"checkpoints/{name}", "policy.checkpoint")
    digest = hashlib.sha256()
    with open(checkpoint, "rb") as handle:
        while chunk := handle.read(COPY_CHUNK_BYTES):
            digest.update(chunk)
    if digest.hexdigest() != index.policy.checkpoint_sha256:
        raise ImportErrorDetail(
            f"policy.checkpoint_sha256: not the checksum of {checkpoint}; the replays were "
            f"recorded from another checkpoint: run `trainer record {run_dir} --all` again")


def import_run(session: Session, run_dir: Path, replays_root: Path,
               catalog: dict[str, Scenario] | None = None) -> ImportSummary:
    """Import one run in one transaction: every row and replay file, or (refused) none.
    ``catalog``: the scenarios its episodes may be of (default: the shipped catalog; the
    ``backend import`` command adds the imported generated ones)."""
    run_dir = Path(run_dir)
    catalog = catalog if catalog is not None else default_catalog()
    index = load_index(run_dir, catalog)
    _check_checkpoint(run_dir, index)
    replays_base = _replays_folder(run_dir)
    episodes = [_checked_entry(catalog, replays_base, number, entry)
                for number, entry in enumerate(index.entries)]  # all refused before any write
    replays_root = Path(replays_root)
    replays_root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=replays_root))
    try:
        summary, staged = _add_rows(session, run_dir, index, episodes, staging)
        session.commit()
    except BaseException:
        session.rollback()
        shutil.rmtree(staging, ignore_errors=True)
        raise
    try:
        for relative in staged:
            (replays_root / relative).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / relative, replays_root / relative)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return summary


def _add_rows(session: Session, run_dir: Path, index: ReplayIndex, episodes: list[_Episode],
              staging: Path) -> tuple[ImportSummary, list[str]]:
    """The run's rows, added (not committed), and its new replays copied under ``staging``;
    returns the summary and the replays' paths relative to the replay folder."""
    meta = index.policy
    sha = meta.checkpoint_sha256
    policy = session.scalar(select(Policy).where(Policy.checkpoint_sha256 == sha))
    created = policy is None
    if policy is None:
        policy = Policy(checkpoint_sha256=sha, name=meta.name, algo=meta.algo, seed=meta.seed,
                        trained_on=meta.trained_on, reward_preset=meta.reward_preset,
                        memory=meta.memory, run_name=run_dir.name[:128])
        session.add(policy)
        session.flush()
    decisions, staged = 0, []
    for number, episode in enumerate(episodes):
        entry = episode.entry
        outcome = {"policy_id": policy.id, "scenario_id": entry.scenario,
                   "option_id": episode.option, "hit": entry.hit, "hit_object": entry.hit_object,
                   "impact_speed_kmh": entry.impact_speed_kmh}
        if episode.decides and session.scalar(select(Decision).where(
                Decision.policy_id == policy.id, Decision.scenario_id == entry.scenario)) is None:
            session.add(Decision(**outcome, episode_return=entry.return_))
            decisions += 1
        replay = session.scalar(select(Replay).where(
            Replay.policy_id == policy.id, Replay.scenario_id == entry.scenario,
            Replay.episode == entry.episode))
        if replay is None:
            relative = f"{sha}/{entry.scenario}-ep{entry.episode}.viser"
            (staging / relative).parent.mkdir(parents=True, exist_ok=True)
            digest = _copy_hashing(episode.source, staging / relative, MAX_REPLAY_BYTES,
                                   f"entries[{number}].replay")
            staged.append(relative)
            variants = _stage_variants(episode, number, sha, relative, staging, staged)
            session.add(Replay(**outcome, episode=entry.episode, noise=entry.noise,
                               duration_s=entry.duration_s, file=relative, sha256=digest,
                               variants=variants or None))
        elif not replay.variants and episode.variants:  # imported before it had variants
            replay.variants = _stage_variants(episode, number, sha, replay.file, staging,
                                              staged)
    if not session.scalar(select(TrainingWindow.id).where(TrainingWindow.policy_id == policy.id)
                          .limit(1)):
        _import_windows(session, policy, RunDir(run_dir).windows_csv)
    session.flush()
    return ImportSummary(policy=meta.name, created_policy=created, decisions_added=decisions,
                         replays_added=len(staged)), staged


def _stage_variants(episode: _Episode, number: int, sha: str, file: str, staging: Path,
                    staged: list[str]) -> dict[str, str]:
    """Copy an episode's variants under ``staging`` (the one that is ``replay`` itself is
    ``file``, not copied twice); returns variant key -> path under the replay folder."""
    entry, variants = episode.entry, {}
    for key, source in episode.variants.items():
        if source == episode.source:
            variants[key] = file
            continue
        relative = f"{sha}/{entry.scenario}-ep{entry.episode}-{key}.viser"
        _copy_hashing(source, staging / relative, MAX_REPLAY_BYTES,
                      f"entries[{number}].variants.{key}")
        staged.append(relative)
        variants[key] = relative
    return variants


def _import_windows(session: Session, policy: Policy, path: Path) -> None:
    """The run's per-window training metrics, for the study's Table 6 and the reward curves."""
    if not path.exists():
        return
    for number, row in enumerate(read_csv(path), start=2):
        try:
            window = TrainingWindow(policy_id=policy.id, window=int(row["window"]),
                                    step=int(row["step"]), min_return=float(row["min"]),
                                    mean_return=float(row["mean"]),
                                    max_return=float(row["max"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ImportErrorDetail(f"{path}: line {number}: not a window row ({exc!r})") from exc
        session.add(window)
