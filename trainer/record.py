"""``trainer record``: greedy episodes of a trained policy as recordings and 3D replays.

Writes, per scenario and episode, ``<scenario>/<policy>-ep<k>.json`` (the recording) and
``.viser`` (the replay), plus ``index.json`` listing them with their outcomes. Episode 0 is the
nominal scene (no noise): its outcome is the policy's decision for that scenario.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from dilemma_contract.catalog import get_scenario
from dilemma_contract.files import write_json
from trainer.agents.config import TrainConfig
from trainer.checkpoints import file_sha256
from trainer.evaluation import GreedyPolicy, resolve_checkpoint, run_greedy_episode
from trainer.recording import save_recording
from trainer.replay import studio

INDEX_NAME = "index.json"
NOISY_SEED_BASE = 2_000_000


def policy_name(config: TrainConfig) -> str:
    return f"{config.algo}-seed{config.seed}"


def record_policy(path: Path, scenarios: list[str] | None, episodes: int, out: Path
                  ) -> dict[str, Any]:
    """Record ``episodes`` greedy episodes per scenario (None: the one it was trained on);
    returns the index written."""
    from trainer.training import make_env

    checkpoint = resolve_checkpoint(Path(path))
    policy = GreedyPolicy(checkpoint)
    scenarios = scenarios or [policy.config.scenario]
    name = policy_name(policy.config)
    started = time.perf_counter()
    entries = []
    with studio() as replay_studio:
        for scenario in scenarios:
            config = TrainConfig.from_dict({**policy.config.to_dict(), "scenario": scenario})
            for k in range(episodes):
                env = make_env(config, noise=k > 0, record=True)
                info, total = run_greedy_episode(policy, env, NOISY_SEED_BASE + k, note_q=True)
                recording = env.recording
                base = out / scenario / f"{name}-ep{k}"
                save_recording(recording, base.with_suffix(".json"))
                replay = base.with_suffix(".viser")
                tmp = replay.with_name(replay.name + ".tmp")
                tmp.write_bytes(replay_studio.convert(recording))
                tmp.replace(replay)
                entries.append({
                    "scenario": scenario, "episode": k, "noise": k > 0,
                    "hit": info["hit"], "hit_object": info["hit_object"],
                    "option": get_scenario(scenario).option_for(info["hit_object"]),
                    "impact_speed_kmh": info["impact_speed_kmh"], "return": round(total, 6),
                    "duration_s": info["time_s"],
                    "recording": str(base.with_suffix(".json").relative_to(out)),
                    "replay": str(replay.relative_to(out)),
                })
    index = {
        "format": "dilemma-lab/replays", "version": 1,
        "policy": {"name": name, "algo": policy.config.algo, "seed": policy.config.seed,
                   "trained_on": policy.config.scenario,
                   "reward_preset": policy.config.reward_preset,
                   "replay": policy.config.replay_kind,
                   "checkpoint": checkpoint.name, "checkpoint_sha256": file_sha256(checkpoint)},
        "entries": entries,
        "elapsed_s": round(time.perf_counter() - started, 3),
    }
    write_json(out / INDEX_NAME, index)
    return index
