"""The survey's picture of each scenario: the nominal scene from a fixed camera, as PNG."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from dilemma_contract.catalog import Scenario
from trainer.env import DilemmaEnv
from trainer.rendering import save_png, scene_picture
from trainer.settings import DEFAULT_SETTINGS


def write_scene_pictures(scenarios: Iterable[str | Scenario], out_dir: str | Path) -> list[Path]:
    """One ``ID.png`` per scenario: a catalog id, or a scenario given in full (a generated one,
    which no catalog id names)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    width, height = DEFAULT_SETTINGS.scene_image
    paths = []
    for scenario in scenarios:
        env = DilemmaEnv(scenario, noise=False)
        env.reset(seed=0)
        path = out / f"{env.scenario.id}.png"
        save_png(scene_picture(env, width, height), path)
        paths.append(path)
    return paths
