"""The committed checkpoint fixtures and the logits they gave when they were saved:

* tests/fixtures/checkpoint_0_1_0: a tiny `swinplus` policy saved by lerobot-train before the package
  was restructured;
* tests/fixtures/checkpoint_a568bd2: one saved by `lerobot_fixtures.make_checkpoint` at commit a568bd2
  (git tag `retired-levers`), the last with the retired config fields, every one of them in its
  config.json at its default (two frames, the hidden patch layer, screens pooled over two frames).

`python tests/checkpoint_fixture.py --write [NAME]` records a fixture's logits (run once, by the code
that saved the checkpoint); tests/test_checkpoint_fixture.py checks that today's code loads the same
folders through `from_pretrained` and lerobot's processor factory and gives the same logits.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

FIXTURES = Path(__file__).parent / "fixtures"
FIXTURE = FIXTURES / "checkpoint_0_1_0"
RETIRED_FIXTURE = FIXTURES / "checkpoint_a568bd2"


def expected_logits_file(path: Path) -> Path:
    """Where the logits that the fixture at `path` gave when it was saved are kept."""
    return path.parent / f"{path.name}_logits.json"


EXPECTED = expected_logits_file(FIXTURE)
GAMES = 2
STEPS = 3


def fixture_logits(path: Path = FIXTURE) -> list[list[list[float]]]:
    """`(STEPS, GAMES, K)` logits of the checkpoint at `path` on seeded random screens, played as
    lerobot-eval plays them: the saved preprocessor, then `action_logits` step by step (its frame queue
    included)."""
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_swinplus import SwinPlusPolicy

    policy = SwinPlusPolicy.from_pretrained(path).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(path))
    generator = torch.Generator().manual_seed(0)
    policy.reset()
    out = []
    with torch.no_grad():
        for _ in range(STEPS):
            # (B, 3, 210, 160) float in [0, 1], as lerobot's env preprocessing hands images over.
            screen = torch.randint(0, 256, (GAMES, 3, 210, 160), generator=generator).float() / 255
            batch = pre({"observation.image": screen})
            out.append(policy.action_logits(batch).tolist())
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("name", nargs="?", default=FIXTURE.name, help="the fixture folder's name")
    parser.add_argument("--write", action="store_true", help="record the logits in NAME_logits.json")
    args = parser.parse_args()
    path = FIXTURES / args.name
    logits = fixture_logits(path)
    if args.write:
        expected_logits_file(path).write_text(json.dumps({"logits": logits}, indent=1) + "\n")
    print(json.dumps(logits))
