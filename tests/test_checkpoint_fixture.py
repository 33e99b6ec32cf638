"""A checkpoint saved before the package was restructured still loads and plays the same.

What a user holds is a `pretrained_model` folder: lerobot finds the policy by the config's `type`,
the processor steps by their registry names, and the weights by their safetensors keys. Moving
modules must change none of them.
"""

from __future__ import annotations

import json

import torch
from checkpoint_fixture import EXPECTED, FIXTURE, fixture_logits
from safetensors.torch import load_file

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy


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
