"""Play Ms. Pac-Man with the mean of several swinplus checkpoints' logits: does an ensemble of training
seeds play better than its members?

    .venv/bin/python scripts/play_ensemble.py CKPT_A CKPT_B [...] --episodes 30 --seed 1000 \
        [--output scores.json]

Each checkpoint reads the screen through its own preprocessor and gives `action_logits` (the mean of
its heads, as `select_action` uses them); the press is the argmax of the mean over checkpoints. The
games are seeded `--seed + i` with the `atari` env's defaults (sticky actions 0.25, to game over),
`--batch-size` at once as lerobot-eval plays a batch. With one checkpoint the scores are lerobot-eval's
(for `reverse_margin` 0, the default: the ensemble's press is a plain argmax, without hysteresis).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from lerobot.envs.utils import preprocess_observation
from tqdm import tqdm

from lerobot_swinplus.game.atari_env import AtariEnv
from lerobot_swinplus.game.play import PolicyPlayer


class EnsemblePlayer:
    """The argmax of the mean logits `(B, K)` of `players` for a batch of `(B, 210, 160, 3)` uint8 screens."""

    def __init__(self, players: list[PolicyPlayer]) -> None:
        names = {tuple(p.action_names) for p in players}
        if len(names) != 1:
            raise ValueError(f"the checkpoints press different action sets: {sorted(names)}")
        self.players = players
        self.action_names = players[0].action_names

    def reset(self) -> None:
        for p in self.players:
            p.reset()

    @torch.inference_mode()
    def __call__(self, screens: np.ndarray) -> np.ndarray:
        obs = preprocess_observation({"pixels": np.ascontiguousarray(screens)})
        logits = torch.stack([p.policy.action_logits(p.pre(dict(obs))) for p in self.players]).mean(0)
        return self.players[0].post(logits.argmax(-1)[:, None]).reshape(-1).numpy()


def play(player: EnsemblePlayer, envs: list[AtariEnv], seeds: list[int]) -> list[float]:
    """One game per env at once, seeded `seeds`, as lerobot-eval's batch plays them: a game that has
    ended is fed its last screen (its presses ignored) until the longest ends. Returns the scores."""
    screens = np.stack([env.reset(seed=s)[0]["pixels"] for env, s in zip(envs, seeds, strict=True)])
    player.reset()
    scores, live = np.zeros(len(envs)), np.ones(len(envs), dtype=bool)
    with tqdm(desc="decisions", unit="step", leave=False) as bar:
        while live.any():
            actions = player(screens)
            for i in np.flatnonzero(live):
                obs, reward, terminated, truncated, _ = envs[i].step(int(actions[i]))
                screens[i], scores[i] = obs["pixels"], scores[i] + float(reward)
                live[i] = not (terminated or truncated)
            bar.update()
            bar.set_postfix(live=int(live.sum()))
    return scores.tolist()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--sticky", type=float, default=0.25, help="repeat_action_probability")
    parser.add_argument("--batch-size", type=int, default=30, help="games played at once")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--output", type=Path, help="write the scores, game by game, as JSON")
    args = parser.parse_args()
    player = EnsemblePlayer([PolicyPlayer(c, threads=args.threads) for c in args.checkpoints])
    seeds = [args.seed + i for i in range(args.episodes)]
    scores: list[float] = []
    for start in range(0, len(seeds), args.batch_size):
        batch = seeds[start : start + args.batch_size]
        envs = [
            AtariEnv(action_names=player.action_names, repeat_action_probability=args.sticky) for _ in batch
        ]
        scores += play(player, envs, batch)
        for env in envs:
            env.close()
    for s, score in zip(seeds, scores, strict=True):
        print(f"seed {s}: {score:.0f}")
    print(f"mean {np.mean(scores):.1f} +- {np.std(scores, ddof=1):.1f} over {len(scores)} episodes")
    if args.output:
        record = {"checkpoints": [str(c) for c in args.checkpoints], "seed": args.seed, "scores": scores}
        args.output.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
