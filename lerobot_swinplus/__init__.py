"""lerobot-swinplus: Swin Transformer+ imitation learning for Atari as a LeRobot plugin.

Importing the package registers the `swinplus` policy config and processor step with lerobot.
"""

from .configuration_swinplus import SwinPlusConfig
from .modeling_swinplus import SwinPlusPolicy
from .processor_swinplus import SwinPlusPreprocessorStep, make_swinplus_pre_post_processors

__all__ = [
    "SwinPlusConfig",
    "SwinPlusPolicy",
    "SwinPlusPreprocessorStep",
    "make_swinplus_pre_post_processors",
]
