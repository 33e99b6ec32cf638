"""Config fields that were measured and not adopted, retired from `SwinPlusConfig`.

Each was a policy option that docs/quality.md measured on paired training seeds and did not adopt
(or one of the paper's constants, which no run changed, or a speed flag that docs/performance.md
measured not to pay: `compile_model`, last at tag `retired-compile-step`, commit 193394d). The git tag
`RETIRED_TAG` is the last commit that has them, so every row of docs/quality.md stays reproducible
there.

A `config.json` saved before the retirement holds every field, the retired ones included, and draccus
refuses a key that is not a field. lerobot reads a saved config through
`PreTrainedConfig.from_pretrained` (`--policy.path` of lerobot-train and lerobot-eval, and every
`PreTrainedPolicy.from_pretrained`); `install_retired_field_check` puts `without_retired` in front of it
for `swinplus` configs. A retired key at its old default (where the old code behaved as today's does)
is dropped and the checkpoint loads as before; a retired key at any other value asked for a behaviour
that no longer exists, and is refused in one line that names the file, the field and the tag. (A
draccus decoder registered for the config class would be simpler, but draccus refuses a class with
its own decoder as a choice of `--policy.type`.)
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from huggingface_hub.constants import CONFIG_NAME
from lerobot.configs import PreTrainedConfig

from .saved_config import saved_config_file

RETIRED_TAG = "retired-levers"
RETIRED_COMMIT = "a568bd2"  # what the tag points at, for a clone that came without tags

# Each retired field and the default at which the old code did what today's code does.
RETIRED_DEFAULTS: dict[str, Any] = {
    # Measured and not adopted (docs/quality.md).
    "history_gap": 1,
    "history_dropout": 0.0,
    "action_lead": 0,
    "travel_weight": 1.0,
    "travel_horizon": 15,  # read only with a travel_weight other than 1
    "keyframe_weight": 1.0,
    "reverse_margin": 0.0,
    "patch_stem": 0,
    "background": "median",
    "inference_head": "mean",
    "int8_heads": False,
    "augmented_loss_weight": None,  # None: Eq. 6's 1/sqrt(N), now always (`head_weights`)
    # A speed flag, the training step compiled: no faster on any CPU measured (docs/performance.md).
    "compile_model": False,
    # The paper's constants, which no run changed (now `configuration_swinplus.IN_CHANNELS`, `MASK_VALUE`).
    "in_channels": 3,
    "mask_value": -100.0,
}

# Retired keys whose value does not matter: read only beside another retired key's non-default value,
# which is refused on its own (`travel_horizon`), or a speed flag under which the same model was
# computed (`compile_model`: a checkpoint trained compiled plays as one trained eager).
INERT = frozenset({"travel_horizon", "compile_model"})


class RetiredFieldError(ValueError):
    """A saved config sets a retired field to a value other than its old default."""


def without_retired(raw: Mapping[str, Any], source: str = "config") -> dict[str, Any]:
    """`raw` (a saved config's fields) without the retired keys, each checked against its old default.

    Raises `RetiredFieldError` for the first retired key at another value.
    """
    kept = dict(raw)
    for name, default in RETIRED_DEFAULTS.items():
        if name not in kept:
            continue
        value = kept.pop(name)
        if name not in INERT and not _same(value, default):
            raise RetiredFieldError(
                f"{source} sets `{name}`={value!r}, a field retired after it was measured and not "
                f"adopted (docs/quality.md); this code only loads it at {default!r}: use lerobot-swinplus "
                f"at git tag `{RETIRED_TAG}` (commit {RETIRED_COMMIT}) for this checkpoint"
            )
    return kept


def _same(value: Any, default: Any) -> bool:
    """Whether a JSON value is `default` (a JSON `1` is the float default 1.0; `false` is not 0)."""
    if default is None or isinstance(default, bool):
        return value is default
    if isinstance(default, str):
        return value == default
    return isinstance(value, int | float) and not isinstance(value, bool) and value == default


def install_retired_field_check(policy_type: str) -> None:
    """Wrap `PreTrainedConfig.from_pretrained` (once) so that a saved `policy_type` config passes
    through `without_retired` before draccus parses it; every other config is read unchanged."""
    original = PreTrainedConfig.from_pretrained.__func__
    if getattr(original, "_checks_retired_fields", None) == policy_type:
        return

    def from_pretrained(cls: type, pretrained_name_or_path: str | Path, **kwargs: Any) -> Any:
        path = saved_config_file(pretrained_name_or_path, kwargs)
        raw = json.loads(path.read_text()) if path is not None else {}
        if raw.get("type") != policy_type or not RETIRED_DEFAULTS.keys() & raw.keys():
            return original(cls, pretrained_name_or_path, **kwargs)
        with tempfile.TemporaryDirectory() as folder:
            (Path(folder) / CONFIG_NAME).write_text(json.dumps(without_retired(raw, source=str(path))))
            return original(cls, folder, **kwargs)

    from_pretrained._checks_retired_fields = policy_type  # type: ignore[attr-defined]
    PreTrainedConfig.from_pretrained = classmethod(from_pretrained)  # type: ignore[method-assign]
