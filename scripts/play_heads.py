"""Play the checkpoints of a `swinplus-table4` run again with another inference head, so that two heads of
the same trained weights pair by training seed and by game (`scripts/compare_cells.py`).

    .venv/bin/python scripts/play_heads.py runs/h2cells:swinplus --head 2 --output runs/h2play \\
        --first-seed 1000 --max-pool-frames 2
    .venv/bin/python scripts/compare_cells.py runs/h2play:swinplus runs/h2cells:swinplus

The head is an inference flag (`--policy.inference_head`): training is the same for every head, so the
checkpoint is the control's own and only the decision differs. The games show the screens each
checkpoint was trained on (its config's `max_pool_frames`; `--max-pool-frames` overrides it, for a
checkpoint older than that field). Each cell is written as `OUTPUT/<row>/seed<S>/cell.json`: the source
cell's record with the new `scores`, `game_seeds` and `life_ends` (from these games' episode logs), and
`heldout` the chosen head's held-out accuracy from the source cell's `heldout_heads` (`mean`: the
source's own figure when it played the mean).
`--jobs` plays that many checkpoints side by side, one CPU thread each.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerobot_swinplus.game import life_ends
from lerobot_swinplus.game.episode_log import read_episode_logs
from lerobot_swinplus.jobs.commands import eval_command, eval_scores, gather, run, side_by_side
from lerobot_swinplus.jobs.table4.cells import read_cells
from lerobot_swinplus.policy.action_choice import HEAD_CHOICES


def head_heldout(cell: dict, head: str) -> float:
    """The held-out accuracy of `head` (one of `HEAD_CHOICES`) as the source cell measured it."""
    if head == "mean":
        return float(cell["heldout"])
    heads = [cell["heldout_heads"][f"h{k}"] for k in range(len(cell["heldout_heads"]))]
    index = {"first": 0, "last": -1}.get(head)
    return float(heads[int(head) if index is None else index])


def play(cell: dict, run_dir: Path, out_dir: Path, args: argparse.Namespace) -> dict:
    """Play one source cell's checkpoint with `args.head` and write its cell record under `out_dir`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt = run_dir / cell["checkpoint"]
    pool = args.max_pool_frames or json.loads((ckpt / "config.json").read_text()).get("max_pool_frames", 1)
    episodes = out_dir / "eval" / "episodes"
    cmd = eval_command(
        ckpt, out_dir / "eval", args.episodes, args.first_seed, episode_log_dir=episodes, max_pool_frames=pool
    )
    run([*cmd, f"--policy.inference_head={args.head}"], out_dir / "eval.log", threads=1)
    scores = eval_scores(out_dir / "eval")
    played = {
        **cell,
        "scores": scores,
        "life_ends": life_ends.summarise(read_episode_logs(episodes)),
        "game_seeds": list(range(args.first_seed, args.first_seed + args.episodes)),
        "heldout": head_heldout(cell, args.head),
        "inference_head": args.head,
        "source_checkpoint": str(ckpt),
    }
    (out_dir / "cell.json").write_text(json.dumps(played, indent=1))
    print(f"seed {cell['seed']}: head {args.head}, mean {np.mean(scores):,.1f} on {len(scores)} games")
    return played


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("source", help="RUN[:ROW] of a swinplus-table4 run whose checkpoints are kept")
    parser.add_argument("--head", required=True, choices=HEAD_CHOICES, help="--policy.inference_head")
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--first-seed", type=int, default=1000, help="game i is reset with seed + i")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument(
        "--max-pool-frames", type=int, default=None, help="--env.max_pool_frames (default: the checkpoint's)"
    )
    parser.add_argument("--seeds", default=None, help="training seeds to play (default: every cell)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    run_dir, row, cells = read_cells(args.source, "play_heads")
    if args.seeds:
        wanted = {int(s) for s in args.seeds.split(",")}
        cells = [c for c in cells if c["seed"] in wanted]
        if not cells:
            raise SystemExit(f"play_heads: {args.source!r} holds no cell of training seeds {args.seeds}")
    with side_by_side(args.jobs, "play_heads") as pool:
        gather([pool.submit(play, c, run_dir, args.output / row / f"seed{c['seed']}", args) for c in cells])


if __name__ == "__main__":
    main()
