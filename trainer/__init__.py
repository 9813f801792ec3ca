"""Dilemma Lab's trainer: the dilemma simulator, scenario catalog, rewards and agents.

Importing the package registers the ``dilemma-v0`` gymnasium environment.
"""

from gymnasium.envs.registration import register, registry

ENV_ID = "dilemma-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="trainer.env:DilemmaEnv")

__all__ = ["ENV_ID"]
