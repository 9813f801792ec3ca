"""``backend import RUN_DIR``: register a run's policy, its decision per scenario and its replays.

Reads only what the trainer wrote (``RUN_DIR/replays/index.json`` from ``trainer record``);
copies the replay files under ``DATA_DIR/replays``. Importing the same run twice changes nothing:
policies are keyed by checkpoint hash, decisions and replays by (policy, scenario, episode).
Names from the index never become paths unchecked, so a crafted index cannot write outside the
data directory.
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
from trainer.catalog import OUTCOMES, default_catalog
from trainer.rundir import RunDir, read_csv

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
    replays_base = run_dir / "replays"
    target_dir = replays_root / sha[:16]
    for entry in index["entries"]:
        scenario = _safe(entry.get("scenario"), "entries.scenario")
        if scenario not in catalog:
            raise ImportErrorDetail(f"entries.scenario: {scenario!r} is not in the catalog")
        episode = int(entry["episode"])
        hit = entry.get("hit") or "none"
        if hit not in OUTCOMES:
            raise ImportErrorDetail(f"entries.hit: {hit!r} is not an outcome")
        source = _inside(replays_base, str(entry["replay"]), "entries.replay")
        if source.suffix != ".viser" or not source.is_file():
            raise ImportErrorDetail(f"entries.replay: {entry['replay']!r} is not a .viser file")
        if episode == 0 and not entry.get("noise") and session.scalar(select(Decision).where(
                Decision.policy_id == policy.id, Decision.scenario_id == scenario)) is None:
            session.add(Decision(policy_id=policy.id, scenario_id=scenario, hit=hit,
                                 hit_object=entry.get("hit_object"),
                                 impact_speed_kmh=entry.get("impact_speed_kmh"),
                                 episode_return=float(entry["return"])))
            decisions += 1
        exists = session.scalar(select(Replay).where(Replay.policy_id == policy.id,
                                                     Replay.scenario_id == scenario,
                                                     Replay.episode == episode))
        if exists is None:
            data = source.read_bytes()
            relative = f"{sha[:16]}/{scenario}-ep{episode}.viser"
            target_dir.mkdir(parents=True, exist_ok=True)
            destination = replays_root / relative
            tmp = destination.with_name(destination.name + ".tmp")
            tmp.write_bytes(data)
            tmp.replace(destination)
            session.add(Replay(policy_id=policy.id, scenario_id=scenario, episode=episode,
                               noise=bool(entry.get("noise")), hit=hit,
                               hit_object=entry.get("hit_object"),
                               impact_speed_kmh=entry.get("impact_speed_kmh"),
                               duration_s=float(entry.get("duration_s") or 0.0), file=relative,
                               sha256=hashlib.sha256(data).hexdigest()))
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
