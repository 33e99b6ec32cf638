"""The game side: the `atari` env that lerobot-eval plays (`atari_env`, `configuration_atari`,
`episode_log`), the scripted expert that plays and labels Ms. Pac-Man (`expert/`), the recorder that
writes its games in the AGC layout (`recorder`, `record_cli`: `agc-record`), the actor that plays a
checkpoint outside lerobot-eval (`play`) and the reference agents' score cache (`baseline_cache`).

Importing this package registers the env:

* `AtariEnvConfig` is registered with lerobot as `--env.type=atari`;
* `gym_atari/<task>` (every ALE task, e.g. `gym_atari/MsPacman-v5`) is registered with gymnasium.
"""

from .atari_env import AtariEnv, map_action_names, register_atari_envs
from .configuration_atari import AtariEnvConfig, check_action_names

__all__ = [
    "AtariEnv",
    "AtariEnvConfig",
    "check_action_names",
    "map_action_names",
    "register_atari_envs",
]
