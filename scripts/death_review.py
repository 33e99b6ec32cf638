"""What a policy does in the decisions before a ghost catches it, judged by the expert's look-ahead.

    .venv/bin/python scripts/death_review.py CKPT/pretrained_model --seed 1000 --episodes 15 [--depth 4]

The policy plays as in lerobot-eval (`PolicyPlayer`, the atari env's defaults, its screens pooled as
the checkpoint was trained). At every decision the expert's planner also rolls out each press from a
clone of the emulator, `--depth` decisions deep, holding it; a rollout that loses the life dies. The
planner reads RAM, the policy only the screens, and the planner never presses: the games are the
policy's own (row 54's seed-1 checkpoint scores 1,300 on game seed 1000 here, as in its cell).

For each lost life (and each game's end) it prints, and `--output` keeps as JSON:
- whether, at the last decision where some press survives the look-ahead, the policy's press dies,
  and what it was against the planner's choice: held its heading, reversed, or turned;
- for the 8 decisions before the life's last playable one, how often the planner's choice is to
  reverse and how often the policy pressed the planner's choice; and both on every playable decision.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import ale_py
import numpy as np

from lerobot_swinplus.game.atari_env import AtariEnv
from lerobot_swinplus.game.expert import mspacman_ram as ram_map
from lerobot_swinplus.game.expert.planner import DEATH_PENALTY, HEADING_BONUS, REVERSE, LookaheadPlanner
from lerobot_swinplus.game.play import PolicyPlayer

LOOK_BACK = 8  # decisions before the last playable one


def press_values(
    planner: LookaheadPlanner, ale: ale_py.ALEInterface, screen: np.ndarray
) -> np.ndarray | None:
    """`(4,)` values of UP, RIGHT, LEFT, DOWN as `LookaheadPlanner.choose` weighs them, at
    `planner.depth` everywhere and without its tie-breaks, or None on a frozen board. A press into
    walls all along the path repeats the heading's rollout, so it gets the heading's value."""
    found = planner.press_values(ale, screen, depth=planner.depth)
    if found is None:
        return None
    values, heading = found
    values[np.isinf(values)] = values[heading]
    values[heading] += HEADING_BONUS
    return values


def play(player: PolicyPlayer, env: AtariEnv, planner: LookaheadPlanner, seed: int) -> list[dict]:
    """One game: per decision the policy's press, the heading, the press values and the planner's
    choice (both None when frozen), and the lives before the press."""
    obs, _ = env.reset(seed=seed)
    player.reset()
    planner.reset(seed)
    decisions = []
    while True:
        ram = env.ale.getRAM()
        values = press_values(planner, env.ale, env.ale.getScreenRGB())
        press = player(obs["pixels"])
        decisions.append(
            {
                "press": press,
                "heading": ram_map.HEADING_TO_PAPER.get(int(ram[ram_map.PLAYER_HEADING]), 0),
                "values": None if values is None else values.tolist(),
                "best": None if values is None else int(np.argmax(values)),
                "lives": env.ale.lives(),
            }
        )
        obs, _, terminated, truncated, _ = env.step(press)
        if terminated or truncated:
            return decisions


def kind(press: int, heading: int) -> str:
    return "held heading" if press == heading else "reversed" if press == REVERSE[heading] else "turned"


def review(decisions: list[dict]) -> list[dict]:
    """One row per lost life (and the game's end): the fatal press, and the look-back columns."""
    ends = [t for t in range(1, len(decisions)) if decisions[t]["lives"] < decisions[t - 1]["lives"]]
    rows = []
    for end in [*ends, len(decisions)]:
        last = end - 1
        while last >= 0 and decisions[last]["values"] is None:  # the death animation freezes the board
            last -= 1
        if last < 0:
            continue
        t = last
        while (
            t >= 0 and decisions[t]["values"] is not None and max(decisions[t]["values"]) < -DEATH_PENALTY / 2
        ):
            t -= 1
        row: dict = {"last_playable": last, "doomed_decisions": last - t}
        if t >= 0 and decisions[t]["values"] is not None:
            d = decisions[t]
            row["fatal_press"] = d["values"][d["press"]] < -DEATH_PENALTY / 2
            row["policy"], row["planner"] = kind(d["press"], d["heading"]), kind(d["best"], d["heading"])
        reverse, agree = [], []
        for k in range(1, LOOK_BACK + 1):
            d = decisions[last - k] if last - k >= 0 else {"best": None}
            best = d["best"]
            reverse.append(None if best is None else best == REVERSE[d["heading"]])
            agree.append(None if best is None else d["press"] == best)
        row["planner_reverses"], row["policy_agrees"] = reverse, agree
        rows.append(row)
    return rows


def column_means(rows: list[dict], key: str) -> str:
    cols = zip(*(r[key] for r in rows), strict=True)
    return " ".join(f"{np.mean([v for v in c if v is not None]):.2f}" for c in cols)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=15)
    parser.add_argument("--depth", type=int, default=4, help="look-ahead decisions per press")
    parser.add_argument("--output", type=Path, help="write the per-life rows as JSON")
    args = parser.parse_args()
    player = PolicyPlayer(args.checkpoint)
    env = AtariEnv(action_names=player.action_names, max_pool_frames=player.policy.config.max_pool_frames)
    planner = LookaheadPlanner(depth=args.depth)
    rows, everywhere = [], []  # everywhere: (planner reverses, policy agrees) on every playable decision
    for seed in range(args.seed, args.seed + args.episodes):
        decisions = play(player, env, planner, seed)
        everywhere += [
            (d["best"] == REVERSE[d["heading"]], d["press"] == d["best"])
            for d in decisions
            if d["best"] is not None
        ]
        lives = review(decisions)
        rows += [{"seed": seed, **r} for r in lives]
        print(f"seed {seed}: {len(lives)} lives, {len(decisions)} decisions", flush=True)
    judged = [r for r in rows if "fatal_press" in r]
    fatal = [r for r in judged if r["fatal_press"]]
    print(f"{len(rows)} lives; {len(judged)} with a decision where some press survives the look-ahead")
    print(f"  the policy's press died there: {len(fatal)} ({len(fatal) / max(len(judged), 1):.0%})")
    for (policy, planner_kind), n in Counter((r["policy"], r["planner"]) for r in fatal).most_common():
        print(f"    policy {policy}, planner {planner_kind}: {n}")
    print(f"  decisions before the last playable one: 1 .. {LOOK_BACK}")
    print(f"  the planner would reverse: {column_means(rows, 'planner_reverses')}")
    print(f"  the policy pressed its choice: {column_means(rows, 'policy_agrees')}")
    reverse, agree = np.mean(everywhere, 0)
    print(
        f"  on all {len(everywhere)} playable decisions: the planner would reverse {reverse:.2f},"
        f" the policy pressed its choice {agree:.2f}"
    )
    if args.output:
        args.output.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
