"""The `atari` env for lerobot-eval: importing this package registers it.

* `AtariEnvConfig` is registered with lerobot as `--env.type=atari`;
* `gym_atari/<task>` (every ALE task, e.g. `gym_atari/MsPacman-v5`) is registered with gymnasium.
"""

from .atari_env import AtariEnv, map_action_names, register_atari_envs
from .configuration_atari import AtariEnvConfig, check_action_names, read_policy_action_names

__all__ = [
    "AtariEnv",
    "AtariEnvConfig",
    "check_action_names",
    "map_action_names",
    "read_policy_action_names",
    "register_atari_envs",
]
