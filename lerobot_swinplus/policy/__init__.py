"""The `swinplus` policy, laid out as lerobot lays out its own (`lerobot/policies/<name>/`), in the order
of the paper's section 3:

* `configuration_swinplus`: `SwinPlusConfig`, registered as `--policy.type=swinplus` (Table 3's defaults);
* `processor_swinplus`: the Preprocessor (3.1): background removal, resize, normalisation, as a lerobot
  processor step (`swinplus_preprocessor`);
* `swin_ops`, `backbone_swinplus`: the Swin Transformer+ (3.2): conv patch encoder, padding handler and
  padding mask, blocks ordered plain / shift / shift+reverse (`backbone=swin`: the standard Swin);
* `backbone_vit`, `backbone_dt`: the Table 4 baselines (ViT, Decision Transformer); `backbones`: the
  one a config names;
* `modeling_swinplus`: the Action model (3.3), one head per block and the weighted loss, as a lerobot
  `PreTrainedPolicy`;
* `model_card`: the hub model card of a checkpoint.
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
