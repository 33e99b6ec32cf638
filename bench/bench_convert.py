"""Benchmark agc-to-lerobot against the plain `add_frame` loop on generated AGC data (not a test).

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_convert.py --frames 4000 --episodes 4

Builds an AGC v2 root of real ALE Ms. Pac-Man frames (tests/agc_fixtures.py), then converts it:
1. the plain loop: one process, `cv2.imread` + `LeRobotDataset.add_frame` per frame with default
   settings, `save_episode` per trajectory, `finalize`;
2. `convert()` (what the CLI runs) in this process, with the default workers (all cores) and with
   `--workers 0`;
3. the `agc-to-lerobot` console script as a subprocess, interpreter start-up and imports included.
Each writes a new dataset; frames/s counts kept frames (all write the same frames); 1 and 2
exclude the one-off lerobot import. Prints one line per variant and the speed-up.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

# Heavy imports (lerobot, torch) stay inside functions: the decode workers are spawned and
# re-import this main module, and must not pay for torch (as with the console script).


def plain_loop(agc_root: Path, game: str, out: Path) -> int:
    """The baseline: per frame decode + `add_frame` with LeRobotDataset's default settings."""
    import cv2
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_tools.agc_actions import ActionSet
    from dataset_tools.agc_episode import plan_episode
    from dataset_tools.agc_layout import PAPER_ACTIONS, screens_dir, trajectory_path
    from dataset_tools.agc_parser import count_screens, read_trajectory, repair_trajectory
    from dataset_tools.agc_pipeline import episode_columns
    from dataset_tools.lerobot_episodes import agc_features

    actions = ActionSet(PAPER_ACTIONS)
    ds = LeRobotDataset.create(
        f"local/agc_{game}", 60, agc_features(actions.names), root=out, use_videos=False
    )
    n = 0
    tdir = agc_root / "trajectories" / game
    for tid in sorted(int(p.stem) for p in tdir.glob("*.txt")):
        sdir = screens_dir(agc_root, game, tid)
        traj, _ = repair_trajectory(
            read_trajectory(trajectory_path(agc_root, game, tid)), count_screens(sdir)
        )
        plan = plan_episode(traj, actions)
        cols = episode_columns(plan)
        for i, k in enumerate(plan.rows):
            rgb = cv2.imread(str(sdir / f"{k}.png"), cv2.IMREAD_COLOR)[..., ::-1]
            frame = {key: np.array([v[i]]) for key, v in cols.items()}
            ds.add_frame({"observation.image": rgb, **frame, "task": game})
            n += 1
        ds.save_episode()
    ds.finalize()
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=4000, help="AGC rows (screens) in total")
    ap.add_argument("--episodes", type=int, default=4, help="trajectories they are split into")
    ap.add_argument("--workdir", type=Path, default=None, help="where to build (default: a temp folder)")
    args = ap.parse_args()

    from agc_fixtures import make_agc_root

    from dataset_tools.agc_pipeline import default_workers
    from dataset_tools.agc_to_lerobot import convert

    work = Path(args.workdir or tempfile.mkdtemp(prefix="bench_convert_"))
    work.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    root = make_agc_root(work, n_traj=args.episodes, n_frames=args.frames // args.episodes)
    print(
        f"built AGC root: {args.frames} frames in {args.episodes} trajectories, "
        f"{time.perf_counter() - t:.1f} s"
    )
    import lerobot.datasets.lerobot_dataset  # noqa: F401, I001  # one-off import cost, not counted

    results = {}
    out = work / "plain"
    t = time.perf_counter()
    n = plain_loop(root, "mspacman", out)
    results["plain add_frame loop"] = (n, time.perf_counter() - t)

    for label, workers in (
        (f"agc-to-lerobot --workers {default_workers()} (default)", None),
        ("agc-to-lerobot --workers 0", 0),
    ):
        out = work / f"cli_{workers}"
        t = time.perf_counter()
        # stride 1: every row, as the plain loop writes (the bench measures writing, not spacing).
        s = convert(root, "mspacman", out, stride=1, workers=workers, progress=False)
        results[label] = (s["frames"]["kept"], time.perf_counter() - t)

    # The console script end to end, as a user runs it: interpreter start and imports included.
    out = work / "cli_process"
    cmd = [
        sys.executable,
        "-m",
        "dataset_tools.agc_to_lerobot",
        str(root),
        "--game",
        "mspacman",
        "--stride",
        "1",
    ]
    t = time.perf_counter()
    proc = subprocess.run([*cmd, "--output", str(out)], capture_output=True, text=True, check=True, cwd=REPO)
    results["agc-to-lerobot process (incl. start-up)"] = (
        json.loads(proc.stdout)["frames"]["kept"],
        time.perf_counter() - t,
    )

    base = results["plain add_frame loop"]
    for label, (n, dt) in results.items():
        print(
            f"{label:45s} {n:6d} frames {dt:7.2f} s {n / dt:8.1f} frames/s  "
            f"x{(n / dt) / (base[0] / base[1]):.2f}"
        )
    sizes = {
        p.name: sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
        for p in work.iterdir()
        if p.is_dir()
    }
    print("dataset sizes (MB):", {k: round(v / 2**20, 2) for k, v in sizes.items() if k != "agc"})
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
