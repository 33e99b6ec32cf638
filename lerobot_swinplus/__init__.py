"""lerobot-swinplus: Swin Transformer+ imitation learning for Atari as a LeRobot plugin.

Importing the package registers the `swinplus` policy config and processor step with lerobot, and
the `atari` env config (`--env.type=atari`) with its gymnasium ids `gym_atari/<task>`, and gives
lerobot 0.6's dataset reader one-column delta-timestamp reads (`column_reads`: the same items, a
fraction of the decoding).
"""

from . import column_reads, envs  # noqa: F401  (envs registers --env.type=atari and gym_atari/<task>)
from .configuration_swinplus import SwinPlusConfig
from .modeling_swinplus import SwinPlusPolicy
from .processor_swinplus import SwinPlusPreprocessorStep, make_swinplus_pre_post_processors

column_reads.install()

__all__ = [
    "SwinPlusConfig",
    "SwinPlusPolicy",
    "SwinPlusPreprocessorStep",
    "make_swinplus_pre_post_processors",
]
