"""`agc-record`: record expert demonstrations in the AGC layout (v2 dialect).

    agc-record --game mspacman --episodes 10 --output DEMO_ROOT [--seed 0] [--noise 0.1] [--workers 2]
    agc-record --game spaceinvaders --episodes 10 --output DEMO_ROOT --policy CKPT --beta 0.3   # DAgger

writes `DEMO_ROOT/trajectories/<game>/<id>.txt` and `DEMO_ROOT/screens/<game>/<id>/<k>.png`, which
`agc-to-lerobot DEMO_ROOT --game <game>` reads unchanged (one row per decision, 15 fps). The games are
those with an expert (`expert.EXPERT_GAMES`): Ms. Pac-Man's maze planner, and the reward look-ahead of
Space Invaders, Q*bert and Video Pinball. Montezuma's Revenge has none.

One row and one screen per decision: screen k is the state visited before decision k, and row k's
action is the **expert's label** for that state (the ALE id of a class of the game's dataset action
set, `agc_games.default_actions`), a fresh expert decision whoever pressed the button. On a frozen
board (an intro, a death animation, a jump in flight), where no press changes the game, the row holds
NOOP and the actors file marks it frozen: the converter drops it, so only decisions that matter
become training frames (in Ms. Pac-Man, whose classes have no NOOP, the press alone drops it too).
Row k's reward is what decision k-1 earned, its score the running total, as in AGC. A last row holds
the final screen, reward, terminal flag (1 at game over, 0 when `--max-steps` cut it) and NOOP: the
rewards add up to the score.

Who pressed: the expert, unless `--policy CKPT --beta B` (DAgger, Ross et al. 2011: the checkpoint's
choice with probability 1 - B) or `--noise E` (a uniformly random button with probability E,
DART-style: the states leave the expert's path, the labels stay the expert's). Presses, actors and
the frozen marks go to `DEMO_ROOT/actors/<game>/<id>.csv` (`frame,actor,action,frozen`; replaying the
presses reproduces the screens). Where the expert values every press (Ms. Pac-Man's planner),
those values go to `DEMO_ROOT/values/<game>/<id>.csv`, one row per labelled decision
(`dataset_tools.agc_values`), DAgger's and noisy episodes' states included.

Episodes play `AtariEnv` under the evaluation protocol (sticky actions 0.25 unless `--sticky`; each
screen is the env's observation, pooled over `--max-pool-frames`), episode e with seed `--seed + e`,
after a no-op start of 0..`--noop-max` emulator frames drawn from that seed. Ids follow the largest id
in DEMO_ROOT (a second run appends), or `--first-id`; an existing id needs `--overwrite`. Screens are
written as the episode plays, the `.txt` last: Ctrl-C (or SIGTERM) removes unfinished episodes. Summaries:
stdout and `DEMO_ROOT/agc_record.jsonl`, one per episode. `--workers N`: N processes.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from dataset_tools.agc_games import check_game, default_actions
from dataset_tools.agc_layout import (
    ALE_ACTION_IDS,
    ALE_ACTION_NAMES,
    AgcRow,
    discard_trajectory,
    screens_dir,
    write_actors,
    write_screen,
    write_trajectory_text,
)
from dataset_tools.agc_values import discard_values, write_values

from .atari_env import DEFAULT_MAX_POOL_FRAMES
from .expert.episodes import EXPERT_GAMES, POLICY, labelled_actor, make_env, make_expert, run_episode
from .play import PolicyPlayer
from .press_values import ValuedPlanner
from .record_plan import ALL_PHASES, DEFAULT_NOOP_MAX, noop_frames_for, plan_ids
from .worker_pool import worker_pool

SUPPORTED_GAMES = EXPERT_GAMES
SUMMARY_FILE = "agc_record.jsonl"
NOOP = ALE_ACTION_IDS["NOOP"]


class RecordingInterrupted(KeyboardInterrupt):
    """Ctrl-C during `record`: `finished` holds the summaries of the episodes kept on disk."""

    def __init__(self, finished: list[dict[str, Any]]) -> None:
        super().__init__(f"interrupted after {len(finished)} finished episode(s)")
        self.finished = finished


@dataclass(frozen=True)
class RecordSettings:
    """Everything that decides how an episode is played (the same in every worker)."""

    game: str = "mspacman"
    frame_skip: int = 4
    sticky: float = 0.25
    max_pool_frames: int = DEFAULT_MAX_POOL_FRAMES
    max_steps: int | None = None
    noop_max: int = DEFAULT_NOOP_MAX
    noop_phases: tuple[int, ...] = ALL_PHASES
    noise: float = 0.0
    policy: str | None = None
    beta: float = 1.0

    def validate(self) -> None:
        check_game(self.game)
        if self.game not in SUPPORTED_GAMES:
            raise ValueError(
                f"no expert plays {self.game!r}; agc-record serves {', '.join(SUPPORTED_GAMES)} (Montezuma's "
                "Revenge trains from an AGC release)"
            )
        for flag in ("sticky", "noise", "beta"):
            if not 0.0 <= (p := getattr(self, flag)) <= 1.0:
                raise ValueError(f"--{flag} must be in [0, 1], got {p}")
        if not 1 <= self.max_pool_frames <= self.frame_skip:
            raise ValueError(f"--max-pool-frames must be in [1, --frame-skip], got {self.max_pool_frames}")
        if self.beta < 1.0 and self.policy is None:
            raise ValueError(f"--beta {self.beta} needs --policy CKPT (the agent that acts otherwise)")
        if self.policy is not None and not (Path(self.policy) / "config.json").is_file():
            raise ValueError(
                f"--policy {self.policy}: no config.json there (expected a pretrained_model folder)"
            )
        if self.noop_max < 0:
            raise ValueError(f"--noop-max must be >= 0, got {self.noop_max}")
        if not self.noop_phases or not set(self.noop_phases) <= set(ALL_PHASES):
            raise ValueError(
                f"--noop-phases must be a non-empty subset of 0,1,2,3, got {list(self.noop_phases)}"
            )
        noop_frames_for(0, self.noop_max, self.noop_phases)  # some start length must fit
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"--max-steps must be >= 1, got {self.max_steps}")


def _discard(root: Path, game: str, traj_id: int) -> None:
    """Remove a trajectory's files, its values file included."""
    discard_trajectory(root, game, traj_id)
    discard_values(root, game, traj_id)


class Recorder:
    """The env, the planner and (for DAgger) the policy of one process, reused across episodes."""

    def __init__(self, settings: RecordSettings) -> None:
        self.settings = settings
        self.env = make_env(
            settings.game,
            frameskip=settings.frame_skip,
            repeat_action_probability=settings.sticky,
            max_pool_frames=settings.max_pool_frames,
            render_mode="rgb_array",
        )
        # Ms. Pac-Man's planner keeps its press values for the values file; the others write none.
        self.planner = (
            ValuedPlanner(frameskip=settings.frame_skip)
            if settings.game == "mspacman"
            else make_expert(settings.game, frameskip=settings.frame_skip)
        )
        # The ALE id of each class the expert labels with.
        self.label_ids = [ALE_ACTION_IDS[name] for name in default_actions(settings.game)]
        self.player = None
        if settings.policy is not None:
            self.player = PolicyPlayer(settings.policy)
            if tuple(self.player.action_names) != default_actions(settings.game):
                raise ValueError(
                    f"--policy {settings.policy} presses {self.player.action_names}; {settings.game}'s "
                    f"expert labels {list(default_actions(settings.game))}"
                )

    def close(self) -> None:
        self.env.close()

    def record_episode(
        self, root: Path, traj_id: int, seed: int, progress: bool = True, position: int = 0
    ) -> dict[str, Any]:
        """Play one episode and write it as trajectory `traj_id`; see the module docstring.

        Returns `{"traj_id", "seed", "score", "decisions", "rows", "frozen", "actors", "noop_frames",
        "terminated", "seconds", ...}`.
        """
        s, game = self.settings, self.settings.game
        _discard(root, game, traj_id)  # stale files of a crashed run, or an id being overwritten
        sdir = screens_dir(root, game, traj_id)
        sdir.mkdir(parents=True)
        if self.player is not None:
            self.player.reset()
        actor = labelled_actor(self.planner, seed, other=self.player, beta=s.beta, noise=s.noise)
        noop = noop_frames_for(seed, s.noop_max, s.noop_phases)
        rows: list[AgcRow] = []
        pressed: list[tuple[int, str, int, bool]] = []
        frozen_flags: list[int | None] = []
        valued: list[tuple[int, np.ndarray]] = []  # (row, the expert's values) where it gave them
        score, reward_in, terminal = 0, 0, False
        agreed = labelled = 0  # the policy's presses on labelled states, and those equal to the label
        start = time.perf_counter()
        bar = tqdm(
            total=s.max_steps,
            desc=f"{game} #{traj_id} (seed {seed})",
            unit="dec",
            disable=not progress,
            position=position,
            leave=position == 0,
        )
        try:
            for d in run_episode(self.env, actor, seed, s.max_steps, noop_frames=noop):
                k = len(rows)
                write_screen(sdir / f"{k}.png", d.screen)
                # A frozen board (no label) is written as NOOP and marked frozen: the converter drops it.
                label = NOOP if d.label is None else self.label_ids[d.label]
                # Row k: the state seen at decision k, the expert's label, what decision k-1 earned.
                rows.append(AgcRow(frame=k, reward=reward_in, score=score, terminal=False, action=label))
                pressed.append((k, d.actor, d.ale_action, d.label is None))
                frozen_flags.append(d.label)
                # The planner's values of this decision: `run_episode` yields it before the next choice.
                values = getattr(self.planner, "last_values", None)
                if d.label is not None and values is not None:
                    valued.append((k, values))
                if d.actor == POLICY and d.label is not None:
                    labelled, agreed = labelled + 1, agreed + (d.action == d.label)
                reward_in = int(d.reward)
                score += reward_in
                terminal = d.terminated
                bar.update()
                bar.set_postfix(score=score, lives=d.lives, refresh=False)
            if not rows:
                raise ValueError(f"max_steps={s.max_steps}: an episode needs at least one decision")
            # The final state: its reward and terminal flag, and NOOP (dropped by the converter).
            k = len(rows)
            write_screen(sdir / f"{k}.png", self.env.observed_screen())
            rows.append(AgcRow(frame=k, reward=reward_in, score=score, terminal=terminal, action=NOOP))
            write_actors(root, game, traj_id, pressed)
            if valued:
                write_values(root, game, traj_id, default_actions(game), valued)
            write_trajectory_text(root, game, traj_id, rows)
        except BaseException:
            # KeyboardInterrupt above all: an episode is on disk whole or not at all.
            _discard(root, game, traj_id)
            raise
        finally:
            bar.close()
        labels = [r.action for r in rows[:-1]]
        frozen = sum(d is None for d in frozen_flags)
        return {
            "traj_id": traj_id,
            "seed": seed,
            "score": score,
            "decisions": len(labels),
            "rows": len(rows),
            "frozen": frozen,
            "training_frames": len(labels) - frozen,
            "labels": {
                ALE_ACTION_NAMES[a]: n
                for a, n in sorted(
                    Counter(a for a, f in zip(labels, frozen_flags, strict=True) if f is not None).items()
                )
            },
            "actors": dict(sorted(Counter(a for _, a, _, _ in pressed).items())),
            "noop_frames": noop,
            "noise": s.noise,
            "max_pool_frames": s.max_pool_frames,
            "policy": s.policy,
            "beta": s.beta,
            # On-policy agreement: how often the policy pressed what the expert would have, on the
            # (unfrozen) states the policy itself reached.
            "policy_labelled": labelled,
            "policy_agreed": agreed,
            "terminated": terminal,
            "seconds": round(time.perf_counter() - start, 2),
        }


# One Recorder per worker process, built by the pool's initializer.
_WORKER: Recorder | None = None


def _init_worker(settings: RecordSettings) -> None:
    global _WORKER
    import torch

    torch.set_num_threads(1)
    _WORKER = Recorder(settings)


def _worker_episode(root: Path, traj_id: int, seed: int, position: int) -> dict[str, Any]:
    assert _WORKER is not None
    return _WORKER.record_episode(root, traj_id, seed, progress=False, position=position)


def record(
    game: str,
    episodes: int,
    output: Path | str,
    seed: int = 0,
    frame_skip: int = 4,
    *,
    sticky: float = 0.25,
    max_pool_frames: int = DEFAULT_MAX_POOL_FRAMES,
    max_steps: int | None = None,
    noop_max: int = DEFAULT_NOOP_MAX,
    noop_phases: Sequence[int] = ALL_PHASES,
    noise: float = 0.0,
    policy: str | Path | None = None,
    beta: float = 1.0,
    first_id: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """Record `episodes` episodes under `output`; returns one summary dict per episode, in id order.

    Args:
        game: AGC game folder name, one of `SUPPORTED_GAMES` (those with an expert).
        seed: episode e is played with `reset(seed=seed + e)`.
        frame_skip: emulator frames per decision (ALE v5: 4).
        sticky: ALE repeat_action_probability (v5: 0.25).
        max_pool_frames: screens pool the decision's last this many emulator frames (`AtariEnv`).
        max_steps: cut each episode after this many decisions (None: play to game over).
        noop_max: longest no-op start, in emulator frames.
        noop_phases: the phases (start length mod 4) a no-op start may have; see `noop_frames_for`.
        noise: probability that a random button replaces a press.
        policy, beta: DAgger; the checkpoint acts with probability 1 - beta.
        first_id, overwrite: see `plan_ids`.
        workers: episodes played at a time, each in its own process.

    Raises:
        RecordingInterrupted: on Ctrl-C / SIGTERM, after removing the unfinished episodes.
    """
    settings = RecordSettings(
        game=game,
        frame_skip=frame_skip,
        sticky=sticky,
        max_pool_frames=max_pool_frames,
        max_steps=max_steps,
        noop_max=noop_max,
        noop_phases=tuple(int(p) for p in noop_phases),
        noise=noise,
        policy=None if policy is None else str(policy),
        beta=beta,
    )
    settings.validate()
    for flag, count in (("episodes", episodes), ("workers", workers)):
        if count < 1:
            raise ValueError(f"--{flag} must be >= 1, got {count}")
    root = Path(output)
    ids = plan_ids(root, game, episodes, first_id, overwrite)
    jobs = [(traj_id, seed + e) for e, traj_id in enumerate(ids)]
    finished: list[dict[str, Any]] = []

    def keep(summary: dict[str, Any]) -> None:
        finished.append(summary)
        with open(root / SUMMARY_FILE, "a") as f:
            f.write(json.dumps(summary) + "\n")

    try:
        if workers == 1:
            recorder = Recorder(settings)
            try:
                for traj_id, s in jobs:
                    keep(recorder.record_episode(root, traj_id, s, progress))
            finally:
                recorder.close()
        else:
            with worker_pool(min(workers, len(jobs)), _init_worker, (settings,)) as pool:
                futures = [pool.submit(_worker_episode, root, t, s, 0) for t, s in jobs]
                bar = tqdm(total=len(jobs), desc=f"{game} episodes", unit="ep", disable=not progress)
                for future in as_completed(futures):
                    keep(future.result())
                    bar.update()
                    bar.set_postfix(score=finished[-1]["score"], refresh=False)
                bar.close()
    except KeyboardInterrupt:
        # The workers have ended (`worker_pool`), so whatever they left half-written goes now; finished
        # episodes stay.
        for traj_id, _ in jobs:
            if traj_id not in {f["traj_id"] for f in finished}:
                _discard(root, game, traj_id)
        raise RecordingInterrupted(sorted(finished, key=lambda f: f["traj_id"])) from None
    return sorted(finished, key=lambda f: f["traj_id"])
