"""What ``trainer record`` does: a trained policy's greedy episodes as recordings and 3D replays.

Writes, per scenario and episode, ``<scenario>/<policy>-ep<k>.json`` (the episode recording,
``trainer.recording``) and one 3D replay per audience and language,
``<scenario>/<policy>-ep<k>-<audience>-<language>.viser`` (``trainer.replay_3d``), plus
``index.json`` (``dilemma_contract.replay_index``) listing them with their outcomes. Episode 0
is the nominal scene (no noise): its outcome is the policy's decision for that scenario.
"""

from __future__ import annotations

import time
from pathlib import Path

from dilemma_contract.catalog import get_scenario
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
from trainer.evaluation import GreedyPolicy, resolve_checkpoint, run_greedy_episode
from trainer.recording import save_recording
from trainer.replay_3d import ReplayStudio, studio
from trainer.run_environment import make_env

NOISY_SEED_BASE = 2_000_000


def policy_name(config: TrainConfig) -> str:
    return f"{config.algo}-seed{config.seed}"


def record_episode(policy: GreedyPolicy, scenario: str, k: int, out: Path,
                   replay_studio: ReplayStudio, language: str) -> RecordedEpisode:
    """Episode ``k`` of ``policy`` on ``scenario`` (noisy unless k is 0): its recording and 3D
    replays (one per audience and language) written under ``out``, and its index entry, whose
    ``replay`` is the researchers' in ``language``."""
    env = make_env(policy.config.with_changes(scenario=scenario), noise=k > 0, record=True)
    info, total = run_greedy_episode(policy, env, NOISY_SEED_BASE + k, note_q=True)
    base = out / scenario / f"{policy_name(policy.config)}-ep{k}"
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
        scenario=scenario, episode=k, noise=k > 0, hit=info["hit"] or "none",
        hit_object=info["hit_object"],
        option=get_scenario(scenario).option_for(info["hit_object"]),
        impact_speed_kmh=info["impact_speed_kmh"], return_=round(total, 6),
        duration_s=info["time_s"], recording=str(recording.relative_to(out)),
        replay=variants[variant_key(RESEARCHER, language)], variants=variants,
    )


def record_policy(path: Path, scenarios: list[str] | None, episodes: int, out: Path,
                  language: str = "en") -> ReplayIndex:
    """Record ``episodes`` greedy episodes per scenario (None: the one it was trained on), their
    3D replays for every audience and language (each entry's ``replay``, what older readers
    play, is the researchers' in ``language``); returns the index written to
    ``out/index.json``."""
    checkpoint = resolve_checkpoint(Path(path))
    policy = GreedyPolicy(checkpoint)
    config = policy.config
    started = time.perf_counter()
    with studio() as replay_studio:
        entries = [record_episode(policy, scenario, k, out, replay_studio, language)
                   for scenario in scenarios or [config.scenario] for k in range(episodes)]
    index = ReplayIndex(
        policy=RecordedPolicy(
            name=policy_name(config), algo=config.algo, seed=config.seed,
            trained_on=config.scenario, reward_preset=config.reward_preset,
            memory=config.memory_kind, checkpoint=checkpoint.name,
            checkpoint_sha256=file_sha256(checkpoint)),
        entries=entries,
        elapsed_s=round(time.perf_counter() - started, 3),
    )
    write_json(out / INDEX_NAME, index)
    return index
