"""The simulator a run's configuration describes, built one way for training, evaluating and
recording it, so a policy is always judged on the scene, reward and observation it learned."""

from __future__ import annotations

from dilemma_contract.training_config import TrainConfig
from trainer.env import DilemmaEnv
from trainer.settings import DEFAULT_SETTINGS, SimulationSettings


def settings_for(config: TrainConfig) -> SimulationSettings:
    """The default simulation, with the run's frame size when it observes frames."""
    if config.image_size is None:
        return DEFAULT_SETTINGS
    width, height = config.image_size
    return DEFAULT_SETTINGS.with_overrides(image_width=width, image_height=height)


def make_env(config: TrainConfig, noise: bool | None = None, record: bool = False) -> DilemmaEnv:
    """The run's environment; ``noise`` overrides the config's (None: keep it)."""
    return DilemmaEnv(config.scenario, reward=config.reward_preset, obs=config.obs,
                      noise=config.noise if noise is None else noise, record=record,
                      settings=settings_for(config))
