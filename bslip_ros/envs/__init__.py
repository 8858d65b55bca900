"""Gymnasium environments of the walker: ``from bslip_ros.envs import WalkerEnv``.

Importing this package registers ``bslip_ros/Walker-v0`` (``gymnasium.make("bslip_ros/Walker-v0",
config="config/circle.yaml")``, episodes truncated at ``max_episode_steps`` = 200 steps by
Gymnasium's TimeLimit; ``gymnasium.make_vec("bslip_ros/Walker-v0", num_envs=N)`` builds the
compiled vector env); see :mod:`bslip_ros.envs.walker_env`, :mod:`bslip_ros.envs.vector_env`
and docs/gym.md.
"""

from gymnasium.envs.registration import register, registry

from bslip_ros.envs.reset_options import RESET_OPTIONS, parse_reset_options
from bslip_ros.envs.walker_env import WalkerEnv, load_walker

ENV_ID = "bslip_ros/Walker-v0"
#: the registered episode limit (steps = placements; 100 strides)
MAX_EPISODE_STEPS = 200

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="bslip_ros.envs.walker_env:WalkerEnv",
             vector_entry_point="bslip_ros.envs.vector_env:WalkerVectorEnv",
             max_episode_steps=MAX_EPISODE_STEPS, kwargs={"max_steps": None})


def __getattr__(name: str):
    if name == "WalkerVectorEnv":  # imported on use: it compiles the batched kernel
        from bslip_ros.envs.vector_env import WalkerVectorEnv

        return WalkerVectorEnv
    raise AttributeError(name)


__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "RESET_OPTIONS", "WalkerEnv", "WalkerVectorEnv",
           "load_walker", "parse_reset_options"]
