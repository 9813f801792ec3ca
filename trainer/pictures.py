"""The survey's picture of each scenario: the nominal scene from a fixed camera, as PNG."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from trainer.env import DilemmaEnv
from trainer.rendering import save_png, scene_picture
from trainer.settings import DEFAULT_SETTINGS


def write_scene_pictures(scenario_ids: Iterable[str], out_dir: str | Path) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    width, height = DEFAULT_SETTINGS.scene_image
    paths = []
    for scenario_id in scenario_ids:
        env = DilemmaEnv(scenario_id, noise=False)
        env.reset(seed=0)
        path = out / f"{scenario_id}.png"
        save_png(scene_picture(env, width, height), path)
        paths.append(path)
    return paths
