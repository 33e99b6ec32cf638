"""Play Ms. Pac-Man with a trained swinplus checkpoint (argmax of `inference_head`) and print, per
decision, the chosen action, its softmax and the player's RAM position; or, with `--episodes N`,
only each episode's score (seeds `--seed + i`, like lerobot-eval).

    .venv/bin/python scripts/trace_policy.py CKPT/pretrained_model --seed 1000 --steps 200
    .venv/bin/python scripts/trace_policy.py CKPT/pretrained_model --episodes 5 --sticky 0.25
"""

from __future__ import annotations

import argparse

import torch
from lerobot.policies.factory import make_pre_post_processors

from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.envs.atari_env import AtariEnv
from lerobot_swinplus.expert.mspacman_ram import PLAYER_X, PLAYER_Y
from lerobot_swinplus.modeling_swinplus import combine_heads


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--sticky", type=float, default=0.0, help="repeat_action_probability")
    parser.add_argument("--episodes", type=int, help="play this many full episodes, print only their scores")
    parser.add_argument("--sample", action="store_true", help="sample from the softmax instead of the argmax")
    args = parser.parse_args()
    torch.set_num_threads(1)
    policy = SwinPlusPolicy.from_pretrained(args.checkpoint).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=args.checkpoint)
    env = AtariEnv(action_names=policy.config.action_names, repeat_action_probability=args.sticky)
    if args.episodes:
        scores = [
            play(policy, pre, env, args.seed + i, None, verbose=False, sample=args.sample)
            for i in range(args.episodes)
        ]
        for i, score in enumerate(scores):
            print(f"seed {args.seed + i}: {score:.0f}")
        print(f"mean {sum(scores) / len(scores):.1f} over {len(scores)} episodes")
    else:
        play(policy, pre, env, args.seed, args.steps, verbose=True, sample=args.sample)


def play(
    policy: SwinPlusPolicy,
    pre,
    env: AtariEnv,
    seed: int,
    steps: int | None,
    verbose: bool,
    sample: bool = False,
) -> float:
    """One episode (or `steps` decisions); returns the score."""
    obs, _ = env.reset(seed=seed)
    rng = torch.Generator().manual_seed(seed)
    score, t = 0.0, 0
    while steps is None or t < steps:
        image = torch.from_numpy(obs["pixels"]).permute(2, 0, 1).float()[None] / 255.0  # (1, 3, 210, 160)
        with torch.no_grad():
            logits = combine_heads(
                policy.head_logits(pre({"observation.image": image})), policy.config.inference_head
            )
        probs = logits.softmax(-1)[0]
        action = int(torch.multinomial(probs, 1, generator=rng)) if sample else int(probs.argmax())
        if verbose:
            ram = env.ale.getRAM()
            print(
                f"{t:5d} {policy.config.action_names[action]:>5} p={probs.numpy().round(2)} "
                f"x={ram[PLAYER_X]} y={ram[PLAYER_Y]} score={score:.0f}"
            )
        obs, reward, terminated, truncated, _ = env.step(action)
        score += float(reward)
        t += 1
        if terminated or truncated:
            break
    return score


if __name__ == "__main__":
    main()
