"""Play Ms. Pac-Man with a trained swinplus checkpoint (through `PolicyPlayer`, i.e. lerobot-eval's calls)
and print, per decision, the chosen action, its softmax, the player's RAM position and the lives; or,
with `--episodes N`, only each episode's score and length (seeds `--seed + i`, like lerobot-eval).

    .venv/bin/python scripts/trace_policy.py CKPT/pretrained_model --seed 1000 --steps 200
    .venv/bin/python scripts/trace_policy.py CKPT/pretrained_model --episodes 5 [--sample]

The game runs under the atari env's defaults (sticky actions 0.25), its screens pooled as the
checkpoint's were (`max_pool_frames` in its config). RAM is read for the printout only; the policy
sees the screens.
"""

from __future__ import annotations

import argparse

from lerobot_swinplus.game.atari_env import AtariEnv
from lerobot_swinplus.game.expert.mspacman_ram import PLAYER_X, PLAYER_Y
from lerobot_swinplus.game.play import PolicyPlayer


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument(
        "--sticky", type=float, default=0.25, help="repeat_action_probability (the atari env's default)"
    )
    parser.add_argument(
        "--max-pool-frames",
        type=int,
        help="screens pooled over this many frames (default: what the checkpoint was trained on)",
    )
    parser.add_argument("--episodes", type=int, help="play this many full episodes, print only their scores")
    parser.add_argument("--sample", action="store_true", help="sample from the softmax instead of the argmax")
    args = parser.parse_args()
    player = PolicyPlayer(args.checkpoint, sample=args.sample, seed=args.seed)
    pool = args.max_pool_frames or player.policy.config.max_pool_frames
    env = AtariEnv(
        action_names=player.action_names, repeat_action_probability=args.sticky, max_pool_frames=pool
    )
    if args.episodes:
        scores = []
        for i in range(args.episodes):
            score, length = play(player, env, args.seed + i, None, verbose=False)
            scores.append(score)
            print(f"seed {args.seed + i}: {score:.0f} ({length} decisions)", flush=True)
        print(f"mean {sum(scores) / len(scores):.1f} over {len(scores)} episodes")
    else:
        play(player, env, args.seed, args.steps, verbose=True)


def play(
    player: PolicyPlayer, env: AtariEnv, seed: int, steps: int | None, verbose: bool
) -> tuple[float, int]:
    """One episode (or `steps` decisions); returns the score and the number of decisions."""
    obs, _ = env.reset(seed=seed)
    player.reset()
    score, t = 0.0, 0
    while steps is None or t < steps:
        action = player(obs["pixels"])
        if verbose:
            ram = env.ale.getRAM()
            probs = "" if player.last_probs is None else f"p={player.last_probs.round(2)}"
            print(
                f"{t:5d} {player.action_names[action]:>5} {probs} x={ram[PLAYER_X]} y={ram[PLAYER_Y]} "
                f"lives={env.ale.lives()} score={score:.0f}"
            )
        obs, reward, terminated, truncated, _ = env.step(action)
        score += float(reward)
        t += 1
        if terminated or truncated:
            break
    return score, t


if __name__ == "__main__":
    main()
