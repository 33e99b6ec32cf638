"""agc-to-lerobot: convert Atari Grand Challenge trajectories into a LeRobot dataset.

    agc-to-lerobot AGC_ROOT --game mspacman --output OUT_DIR [--repo-id local/agc_mspacman]
        [--actions UP,RIGHT,LEFT,DOWN] [--stride K] [--fps F] [--trajectories 3,7 | --max-trajectories N]
        [--min-score S] [--workers N] [--storage image|video] [--recompress LEVEL] [--strict]
        [--overwrite]

One trajectory becomes one episode; format, action-set rule, dialects, quirks and the summary are
documented in docs/dataset.md. `convert()` is the same thing as a function. Defaults: the game's own
action set (`agc_games`) and one dataset frame per env decision (`agc_spacing`).
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dataset_tools.agc_actions import ActionSet
from dataset_tools.agc_episode import EpisodePlan, plan_episode
from dataset_tools.agc_errors import AgcError, AgcFormatError, AgcInputError
from dataset_tools.agc_games import check_game, game_action_set
from dataset_tools.agc_layout import read_frozen, screens_dir, trajectory_path
from dataset_tools.agc_parser import count_screens, read_trajectory, repair_trajectory
from dataset_tools.agc_screens import quiet_opencv
from dataset_tools.agc_spacing import resolve_spacing
from dataset_tools.agc_summary import SUMMARY_FILE, SummaryBuilder
from dataset_tools.agc_values import VALUES_FEATURE, class_values, read_values, values_path
from dataset_tools.atomic_dir import atomic_dir, check_destination
from dataset_tools.cli_signals import signals_raise_keyboard_interrupt

logger = logging.getLogger("agc-to-lerobot")

STORAGES = ("image", "video")


def available_trajectories(agc_root: Path, game: str) -> list[int]:
    """Ids of `<root>/trajectories/<game>/<N>.txt`, ascending."""
    if not agc_root.is_dir():
        raise AgcInputError("AGC root is not a folder", agc_root)
    tdir = agc_root / "trajectories" / game
    if not tdir.is_dir():
        games = sorted(p.name for p in (agc_root / "trajectories").glob("*") if p.is_dir())
        have = f"games here: {', '.join(games)}" if games else "no trajectories/<game>/ folder here"
        raise AgcInputError(f"no trajectories for game {game!r} ({have})", tdir)
    # Only canonical names: `007.txt` would not match the screens folder `7/` that `<N>` names.
    return sorted(int(p.stem) for p in tdir.glob("*.txt") if p.stem.isdigit() and str(int(p.stem)) == p.stem)


def _check_paths(agc_root: Path, output: Path) -> None:
    """Refuse outputs that would write into, or (with --overwrite) delete, the input."""
    root, out = agc_root.resolve(), output.resolve()
    if out == root or root.is_relative_to(out):
        raise AgcInputError("output would contain or replace the AGC input", output)
    for sub in ("trajectories", "screens", "actors", "values"):
        if out.is_relative_to(root / sub):
            raise AgcInputError(f"output may not be inside the AGC {sub}/ folder", output)


def _plan_all(
    agc_root: Path,
    game: str,
    ids: Sequence[int],
    actions: ActionSet,
    stride: int,
    max_trajectories: int | None,
    min_score: float | None,
    strict: bool,
    summary: SummaryBuilder,
) -> list[EpisodePlan]:
    """Read, repair and plan trajectories in `ids` order until `max_trajectories` are kept."""
    plans: list[EpisodePlan] = []
    for tid in ids:
        raw = read_trajectory(trajectory_path(agc_root, game, tid))
        sdir = screens_dir(agc_root, game, tid)
        traj, repairs = repair_trajectory(raw, count_screens(sdir), sdir, strict=strict)
        summary.add_read(raw, repairs)
        for note in repairs.notes:
            logger.warning("%s: %s", raw.path, note)
        values = _class_values(agc_root, game, tid, len(traj), actions, summary)
        plan = plan_episode(traj, actions, stride, read_frozen(agc_root, game, tid), values)
        unvalued = np.isnan(plan.values).any(axis=1) if plan.values is not None else None
        if unvalued is not None and unvalued.any():
            frame = int(plan.rows[unvalued][0])
            raise AgcFormatError(
                f"no values for frame {frame}, a kept frame", values_path(agc_root, game, tid)
            )
        if min_score is not None and plan.score < min_score:
            summary.add_skipped(plan, "min_score")
        elif len(plan) == 0:
            summary.add_skipped(plan, "no_kept_frames")
        else:
            summary.add_converted(plan)
            plans.append(plan)
            if max_trajectories is not None and len(plans) >= max_trajectories:
                break
    return plans


def _class_values(
    agc_root: Path, game: str, tid: int, n_rows: int, actions: ActionSet, summary: SummaryBuilder
) -> np.ndarray | None:
    """Trajectory `tid`'s values file (`agc_values`) in the kept classes' order, or None: no file, or
    one without every kept class (noted in the summary)."""
    found = read_values(agc_root, game, tid, n_rows)
    if found is None:
        return None
    values = class_values(found, actions.names)
    if values is None:
        note = f"{values_path(agc_root, game, tid)} values {list(found[0])}, not every kept class: left out"
        logger.warning("%s", note)
        summary.warnings.append(note)
    return values


def _values_feature(plans: list[EpisodePlan], summary: SummaryBuilder) -> bool:
    """Whether the dataset gets `VALUES_FEATURE`: where every converted trajectory has values. With
    only some, none is kept (a feature must cover every frame), and the summary says so."""
    valued = sum(p.values is not None for p in plans)
    if 0 < valued < len(plans):
        note = f"expert values for {valued} of {len(plans)} converted trajectories: {VALUES_FEATURE} left out"
        logger.warning("%s", note)
        summary.warnings.append(note)
    return valued == len(plans)


def convert(
    agc_root: Path | str,
    game: str,
    output: Path | str,
    *,
    repo_id: str | None = None,
    actions: Sequence[str] | None = None,
    stride: int | None = None,
    trajectories: Sequence[int] | None = None,
    max_trajectories: int | None = None,
    min_score: float | None = None,
    workers: int | None = None,
    storage: str = "image",
    overwrite: bool = False,
    fps: int | None = None,
    strict: bool = False,
    recompress: int | None = None,
    progress: bool = True,
) -> dict:
    """Convert the AGC trajectories of `game` under `agc_root` into a LeRobot dataset at `output`.

    Args:
        repo_id: the dataset's repo id (default `local/agc_<game>`).
        actions: kept ALE action names, in class-index order (default: the game's, `agc_games`).
        stride: keep every stride-th row (default: one frame per env decision, `agc_spacing`: 4 for a
            release, 1 for the recorder's data); fps: dataset fps (default: source rows per second
            / stride).
        trajectories: convert these ids (in this order); max_trajectories: the first N kept ones.
        min_score: skip trajectories whose score (sum of repaired rewards) is below this.
        workers: screen decode processes (default: all cores; 0: decode in this process).
        storage: "image" (lossless PNG in parquet) or "video".
        overwrite: replace an existing `output`.
        strict: treat the release's known quirks as errors instead of repairing them.
        recompress: re-encode screens at this PNG level (0-9) instead of storing their bytes.
        progress: show a progress bar over frames (on a terminal).

    Returns:
        The summary (docs/dataset.md), also written to `output/meta/agc_summary.json`.

    Raises:
        AgcError: bad arguments or bad input, naming the file and line; `output` is untouched.
    """
    t0 = time.perf_counter()
    agc_root, output = Path(agc_root), Path(output)
    repo_id = repo_id or f"local/agc_{game}"
    check_game(game)
    action_set = game_action_set(game, actions)
    spacing = resolve_spacing(agc_root, game, stride, fps)
    stride, fps = spacing.stride, spacing.fps
    if storage not in STORAGES:
        raise AgcInputError(f"--storage must be one of {', '.join(STORAGES)}, got {storage!r}")
    if trajectories is not None and max_trajectories is not None:
        raise AgcInputError("--trajectories and --max-trajectories exclude each other")
    if max_trajectories is not None and max_trajectories < 1:
        raise AgcInputError(f"--max-trajectories must be >= 1, got {max_trajectories}")
    if recompress is not None and not 0 <= recompress <= 9:
        raise AgcInputError(f"--recompress must be a PNG level 0-9, got {recompress}")
    from dataset_tools.agc_pipeline import (
        default_workers,
        write_episodes,
    )  # imports lerobot: after arg checks

    workers = default_workers() if workers is None else workers
    if workers < 0:
        raise AgcInputError(f"--workers must be >= 0, got {workers}")
    check_destination(output, overwrite)
    _check_paths(agc_root, output)
    if spacing.warning:
        logger.warning("%s", spacing.warning)

    available = available_trajectories(agc_root, game)
    if trajectories is not None:
        have = set(available)
        ids = list(dict.fromkeys(trajectories))
        for tid in ids:
            if tid not in have:
                raise AgcInputError(f"trajectory {tid} not found", trajectory_path(agc_root, game, tid))
    else:
        ids = available
    summary = SummaryBuilder(actions=action_set, found=len(available))
    if spacing.warning:
        summary.warnings.append(spacing.warning)
    plans = _plan_all(agc_root, game, ids, action_set, stride, max_trajectories, min_score, strict, summary)
    if not plans:
        raise AgcInputError(
            f"nothing to convert: {summary.read} trajectories read, none with kept frames "
            f"(skipped: {summary.skipped})",
            agc_root / "trajectories" / game,
        )

    with_values = _values_feature(plans, summary)
    from tqdm import tqdm

    n_frames = sum(len(p) for p in plans)
    with (
        atomic_dir(output, overwrite) as (build, _scratch),
        tqdm(total=n_frames, unit="frame", disable=None if progress else True, file=sys.stderr) as bar,
    ):
        stats = write_episodes(
            plans,
            agc_root=agc_root,
            game=game,
            root=build,
            repo_id=repo_id,
            fps=fps,
            action_names=action_set.names,
            values=with_values,
            storage=storage,
            workers=workers,
            recompress=recompress,
            on_frames=bar.update,
        )
        summary.screens_resized = stats.screens_resized
        summary.screens_reencoded = stats.screens_reencoded
        seconds = time.perf_counter() - t0
        result = summary.to_dict(
            tool="agc-to-lerobot",
            game=game,
            agc_root=str(agc_root.absolute()),
            output=str(output.absolute()),
            repo_id=repo_id,
            storage=storage,
            source=spacing.source,
            stride=stride,
            fps=fps,
            values=VALUES_FEATURE if with_values else None,
            min_score=min_score,
            strict=strict,
            workers=workers,
            seconds=round(seconds, 3),
            frames_per_second=round(n_frames / seconds, 1),
        )
        (build / "meta" / SUMMARY_FILE).write_text(json.dumps(result, indent=2) + "\n")
    return result


def _int_list(text: str) -> list[int]:
    try:
        ids = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated trajectory ids, got {text!r}") from None
    if not ids:
        raise argparse.ArgumentTypeError("expected at least one trajectory id")
    return ids


def _name_list(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="agc-to-lerobot",
        description="Convert Atari Grand Challenge (v1 or v2) trajectories into a LeRobot dataset, "
        "one episode per trajectory. See docs/dataset.md.",
    )
    p.add_argument("agc_root", type=Path, help="folder holding trajectories/ and screens/")
    p.add_argument(
        "--game",
        required=True,
        help="AGC game folder name: mspacman, spaceinvaders, qbert, revenge or pinball (also the task string)",
    )
    p.add_argument("--output", required=True, type=Path, help="dataset folder to create")
    p.add_argument("--repo-id", default=None, help="dataset repo id (default local/agc_<game>)")
    p.add_argument(
        "--actions",
        type=_name_list,
        default=None,
        help="kept ALE action names in class order (default: the game's minimal action set in ALE, "
        "Ms. Pac-Man the paper's UP,RIGHT,LEFT,DOWN); a press is labelled with its effect in the game, "
        "frames whose press the set cannot express are dropped",
    )
    p.add_argument(
        "--stride",
        type=int,
        default=None,
        help="keep every k-th row (default: one frame per env decision, 4 for a 60 fps release, 1 for "
        "agc-record's data)",
    )
    p.add_argument(
        "--fps",
        type=int,
        default=None,
        help="dataset fps (default: 60, or 15 for agc-record's data, / stride)",
    )
    sel = p.add_mutually_exclusive_group()
    sel.add_argument("--trajectories", type=_int_list, default=None, help="only these ids, e.g. 3,7")
    sel.add_argument("--max-trajectories", type=int, default=None, help="the first N converted trajectories")
    p.add_argument("--min-score", type=float, default=None, help="skip trajectories scoring below S")
    p.add_argument("--workers", type=int, default=None, help="screen decode processes (default: all cores)")
    p.add_argument("--storage", choices=STORAGES, default="image", help="image (default, lossless) or video")
    p.add_argument(
        "--recompress",
        type=int,
        default=None,
        metavar="LEVEL",
        help="re-encode screens at this PNG level 0-9 (smaller, slower) instead of storing their bytes",
    )
    p.add_argument("--strict", action="store_true", help="known release quirks are errors, not repairs")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument(
        "--push-to-hub",
        action="store_true",
        help="upload the finished dataset to the hub as --repo-id (LeRobotDataset.push_to_hub)",
    )
    p.add_argument("--private", action="store_true", help="with --push-to-hub: create a private repo")
    return p


def push_dataset(root: Path, repo_id: str, game: str, private: bool = False) -> None:
    """Upload a converted dataset through LeRobot's own path (files, dataset card, version tag)."""
    from lerobot.datasets import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    dataset.push_to_hub(tags=["atari", "agc", game, "imitation-learning"], private=private or None)


def main(argv: Sequence[str] | None = None) -> int:
    """The console script: prints the summary as JSON; user errors print one line and return 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.push_to_hub and (not args.repo_id or args.repo_id.startswith("local/")):
        parser.error("--push-to-hub needs --repo-id <user>/<name> (the hub repo to create)")
    logging.basicConfig(level=logging.WARNING, format="agc-to-lerobot: %(levelname)s: %(message)s")
    quiet_opencv()  # this process is ours: bad screens are reported by our one-line errors
    # `kill` (SIGTERM) unwinds like Ctrl-C, so that the temporary output is removed on the way out.
    try:
        with signals_raise_keyboard_interrupt(signal.SIGTERM):
            summary = convert(
                args.agc_root,
                args.game,
                args.output,
                repo_id=args.repo_id,
                actions=args.actions,
                stride=args.stride,
                trajectories=args.trajectories,
                max_trajectories=args.max_trajectories,
                min_score=args.min_score,
                workers=args.workers,
                storage=args.storage,
                overwrite=args.overwrite,
                fps=args.fps,
                strict=args.strict,
                recompress=args.recompress,
            )
    except AgcError as e:
        print(f"agc-to-lerobot: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"agc-to-lerobot: interrupted; nothing was written to {args.output}", file=sys.stderr)
        return 130
    except OSError as e:  # disk full, permissions: not a bug, but not the input's fault either
        print(f"agc-to-lerobot: error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary, indent=2))
    if args.push_to_hub:
        push_dataset(args.output, args.repo_id, args.game, args.private)
        print(f"agc-to-lerobot: pushed {args.output} to the hub as dataset {args.repo_id}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
