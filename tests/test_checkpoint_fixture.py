"""Checkpoints saved before the package was restructured, and before the retired config fields left
it, still load and play the same; a retired field at another value is refused.

What a user holds is a `pretrained_model` folder: lerobot finds the policy by the config's `type`,
the processor steps by their registry names, and the weights by their safetensors keys. Moving
modules must change none of them.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import draccus
import pytest
import torch
from checkpoint_fixture import EXPECTED, FIXTURE, RETIRED_FIXTURE, expected_logits_file, fixture_logits
from lerobot.configs import PreTrainedConfig
from safetensors.torch import load_file

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.retired import RETIRED_DEFAULTS, RETIRED_TAG, RetiredFieldError


def test_the_saved_config_and_weights_match_todays_policy() -> None:
    config = json.loads((FIXTURE / "config.json").read_text())
    assert config["type"] == "swinplus"
    saved = load_file(FIXTURE / "model.safetensors")
    fresh = SwinPlusPolicy(SwinPlusPolicy.from_pretrained(FIXTURE).config)
    assert set(saved) == set(fresh.state_dict())
    assert isinstance(fresh.config, SwinPlusConfig)
    steps = [
        s["registry_name"] for s in json.loads((FIXTURE / "policy_preprocessor.json").read_text())["steps"]
    ]
    assert steps[-1] == "swinplus_preprocessor"


def test_the_saved_checkpoint_gives_the_logits_it_gave_when_saved() -> None:
    expected = torch.tensor(json.loads(EXPECTED.read_text())["logits"])
    got = torch.tensor(fixture_logits(FIXTURE))
    assert got.shape == expected.shape == (3, 2, 4)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-5)
    # The fixture is not degenerate: the games and steps differ.
    assert not torch.allclose(got[0], got[1]) and not torch.allclose(got[:, 0], got[:, 1])


def test_a_checkpoint_saved_with_the_retired_fields_at_their_defaults_plays_as_before() -> None:
    """config.json from the last commit with the retired fields holds all of them, at their defaults:
    it loads, and gives the logits (so the actions) it gave when it was saved."""
    config = json.loads((RETIRED_FIXTURE / "config.json").read_text())
    assert set(RETIRED_DEFAULTS) <= set(config)
    assert {f.name for f in dataclasses.fields(SwinPlusConfig)}.isdisjoint(RETIRED_DEFAULTS)
    loaded = PreTrainedConfig.from_pretrained(RETIRED_FIXTURE)  # as lerobot-eval's --policy.path does
    assert isinstance(loaded, SwinPlusConfig)
    assert (loaded.n_obs_steps, loaded.patch_hidden, loaded.max_pool_frames) == (2, 8, 2)
    expected = torch.tensor(json.loads(expected_logits_file(RETIRED_FIXTURE).read_text())["logits"])
    got = torch.tensor(fixture_logits(RETIRED_FIXTURE))
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-5)
    assert not torch.allclose(got[0], got[1])


@pytest.mark.parametrize(
    ("field", "value"),
    [("history_gap", 2), ("inference_head", "2"), ("int8_heads", True), ("travel_weight", 3.0)],
)
def test_a_retired_field_at_another_value_is_refused_naming_it_and_the_tag(
    tmp_path: Path, field: str, value: object
) -> None:
    ckpt = tmp_path / "pretrained_model"
    shutil.copytree(RETIRED_FIXTURE, ckpt)
    config = json.loads((ckpt / "config.json").read_text())
    config[field] = value
    (ckpt / "config.json").write_text(json.dumps(config))
    for load in (PreTrainedConfig.from_pretrained, SwinPlusPolicy.from_pretrained):
        with pytest.raises(RetiredFieldError) as refused:
            load(ckpt)
        message = str(refused.value)
        assert f"`{field}`={value!r}" in message and RETIRED_TAG in message and "\n" not in message


def test_a_checkpoint_trained_compiled_loads(tmp_path: Path) -> None:
    """`compile_model` was a speed flag (retired): a checkpoint saved with it on plays as before."""
    ckpt = tmp_path / "pretrained_model"
    shutil.copytree(RETIRED_FIXTURE, ckpt)
    config = json.loads((ckpt / "config.json").read_text())
    config["compile_model"] = True
    (ckpt / "config.json").write_text(json.dumps(config))
    assert isinstance(SwinPlusPolicy.from_pretrained(ckpt).config, SwinPlusConfig)


def test_the_retired_fields_are_no_flags() -> None:
    """`--policy.history_gap=2` is an unknown argument, as for any other policy."""
    with pytest.raises(SystemExit):
        draccus.parse(SwinPlusConfig, args=["--history_gap=2"])
