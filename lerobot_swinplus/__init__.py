"""lerobot-swinplus: Swin Transformer+ imitation learning for Atari as a LeRobot plugin.

Importing the package registers the `swinplus` policy config and processor step with lerobot, and
the `atari` env config (`--env.type=atari`) with its gymnasium ids `gym_atari/<task>`, and gives
lerobot 0.6's dataset reader its faster reads (`data`: one-column delta-timestamp reads and, with
`SWINPLUS_SCREEN_CACHE=1`, screens from a decoded cache; the same items, a fraction of the decoding).
"""

import dataset_tools

if getattr(dataset_tools, "OWNER", None) != "lerobot_policy_swinplus":
    raise ImportError(
        f"the `dataset_tools` package imported from {dataset_tools.__file__} is not lerobot-swinplus's "
        "(another installed distribution ships a package of that name): uninstall it, or run from a "
        "separate virtual environment"
    )

from . import data, game  # noqa: F401  (game registers --env.type=atari and gym_atari/<task>)
from .policy import (
    SwinPlusConfig,
    SwinPlusPolicy,
    SwinPlusPreprocessorStep,
    make_swinplus_pre_post_processors,
)

data.install()

__all__ = [
    "SwinPlusConfig",
    "SwinPlusPolicy",
    "SwinPlusPreprocessorStep",
    "make_swinplus_pre_post_processors",
]
