"""Gymnasium environments of the walker: ``from bslip_ros.envs import WalkerEnv``.

Importing this package registers ``bslip_ros/Walker-v0`` (``gymnasium.make("bslip_ros/Walker-v0",
config="config/circle.yaml")``); see :mod:`bslip_ros.envs.walker_env` and docs/gym.md.
"""

from gymnasium.envs.registration import register, registry

from bslip_ros.envs.walker_env import WalkerEnv, load_walker

ENV_ID = "bslip_ros/Walker-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="bslip_ros.envs.walker_env:WalkerEnv")

__all__ = ["ENV_ID", "WalkerEnv", "load_walker"]
