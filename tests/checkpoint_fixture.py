"""The committed checkpoint fixture: a tiny `swinplus` policy saved by lerobot-train before the package
was restructured (tests/fixtures/checkpoint_0_1_0), and the logits it gave then.

`python tests/checkpoint_fixture.py --write` records the logits (run once, by the code that saved the
checkpoint); tests/test_checkpoint_fixture.py checks that today's code loads the same folder through
`from_pretrained` and lerobot's processor factory and gives the same logits.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

FIXTURE = Path(__file__).parent / "fixtures" / "checkpoint_0_1_0"
EXPECTED = FIXTURE.parent / "checkpoint_0_1_0_logits.json"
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
    parser.add_argument("--write", action="store_true", help=f"record the logits in {EXPECTED.name}")
    args = parser.parse_args()
    logits = fixture_logits()
    if args.write:
        EXPECTED.write_text(json.dumps({"logits": logits}, indent=1) + "\n")
    print(json.dumps(logits))
