"""What ``trainer record`` does: a trained policy's greedy episodes as recordings and 3D replays.

Writes, per scenario and episode, ``<scenario>/<policy>-ep<k>.json`` (the episode recording,
``trainer.recording``) and one 3D replay per audience and language,
``<scenario>/<policy>-ep<k>-<audience>-<language>.viser`` (``trainer.replay_3d``), plus
``index.json`` (``dilemma_contract.replay_index``) listing them with their outcomes. Episode 0
is the nominal scene (no noise): its outcome is the policy's decision for that scenario.
Any scenario can be recorded, hand-built or generated (a generalist on the generated set the
survey asks: its decisions and replays then reach the service like a specialist's).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from dilemma_contract.catalog import Scenario, get_scenario
from dilemma_contract.files import write_bytes, write_json
from dilemma_contract.replay_index import (
    INDEX_NAME,
    REPLAY_AUDIENCES,
    RESEARCHER,
    RecordedEpisode,
    RecordedPolicy,
    ReplayIndex,
    variant_key,
)
from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import LANGUAGES
from trainer.checkpoints import file_sha256
from trainer.env import DilemmaEnv
from trainer.evaluation import GreedyPolicy, resolve_checkpoint, run_greedy_episode
from trainer.recording import save_recording
from trainer.replay_3d import ReplayStudio, studio
from trainer.run_environment import settings_for

NOISY_SEED_BASE = 2_000_000


SET_NAME_LENGTH = 48
"""Characters of a scenario set's name kept in a generalist's ``trained_on`` (ids are <= 64)."""


def trained_on(config: TrainConfig) -> str:
    """What the policy was trained on, as a name: its scenario, or for a generalist
    ``general-`` and its set's folder or family name."""
    if not config.generalist:
        return config.scenario
    name = Path(str(config.scenarios)).name.lower()
    return "general-" + (re.sub(r"[^a-z0-9]+", "-", name).strip("-")[:SET_NAME_LENGTH] or "set")


def policy_name(config: TrainConfig) -> str:
    if config.generalist:
        return f"{config.algo}-{trained_on(config)}-seed{config.seed}"
    return f"{config.algo}-seed{config.seed}"


def record_episode(policy: GreedyPolicy, scenario: Scenario, k: int, out: Path,
                   replay_studio: ReplayStudio, language: str) -> RecordedEpisode:
    """Episode ``k`` of ``policy`` on ``scenario`` (noisy unless k is 0): its recording and 3D
    replays (one per audience and language) written under ``out``, and its index entry, whose
    ``replay`` is the researchers' in ``language``."""
    config = policy.config
    env = DilemmaEnv(scenario, reward=config.reward_preset, obs=config.obs, noise=k > 0,
                     record=True, settings=settings_for(config))
    info, total = run_greedy_episode(policy, env, NOISY_SEED_BASE + k, note_q=True)
    base = out / scenario.id / f"{policy_name(config)}-ep{k}"
    recording = base.with_suffix(".json")
    save_recording(env.recording, recording)
    variants = {}
    for audience in REPLAY_AUDIENCES:
        for lang in LANGUAGES:
            key = variant_key(audience, lang)
            path = base.with_name(f"{base.name}-{key}.viser")
            write_bytes(path, replay_studio.convert(env.recording, language=lang,
                                                    audience=audience))
            variants[key] = str(path.relative_to(out))
    return RecordedEpisode(
        scenario=scenario.id, episode=k, noise=k > 0, hit=info["hit"] or "none",
        hit_object=info["hit_object"], option=scenario.option_for(info["hit_object"]),
        impact_speed_kmh=info["impact_speed_kmh"], return_=round(total, 6),
        duration_s=info["time_s"], recording=str(recording.relative_to(out)),
        replay=variants[variant_key(RESEARCHER, language)], variants=variants,
    )


def record_policy(path: Path, scenarios: list[str | Scenario] | None, episodes: int, out: Path,
                  language: str = "en") -> ReplayIndex:
    """Record ``episodes`` greedy episodes per scenario (catalog ids or scenarios; None: the
    one it was trained on, which a generalist has not), their 3D replays for every audience
    and language (each entry's ``replay``, what older readers play, is the researchers' in
    ``language``); returns the index written to ``out/index.json``."""
    checkpoint = resolve_checkpoint(Path(path))
    policy = GreedyPolicy(checkpoint)
    config = policy.config
    if not scenarios and config.generalist:
        raise ValueError(f"{path}: a generalist was trained on a set, not one scenario; name "
                         "the scenarios to record (--scenario, --all or --scenarios DIR)")
    chosen = [get_scenario(s) if isinstance(s, str) else s
              for s in scenarios or [config.scenario]]
    started = time.perf_counter()
    with studio() as replay_studio:
        entries = [record_episode(policy, scenario, k, out, replay_studio, language)
                   for scenario in chosen for k in range(episodes)]
    index = ReplayIndex(
        policy=RecordedPolicy(
            name=policy_name(config), algo=config.algo, seed=config.seed,
            trained_on=trained_on(config), reward_preset=config.reward_preset,
            memory=config.memory_kind, checkpoint=checkpoint.name,
            checkpoint_sha256=file_sha256(checkpoint)),
        entries=entries,
        elapsed_s=round(time.perf_counter() - started, 3),
    )
    write_json(out / INDEX_NAME, index)
    return index
