"""The games beyond Ms. Pac-Man: the reward look-ahead expert, `agc-record --game`, the frozen-board
marks where NOOP is a class, lives from ALE, and `swinplus-pipeline --game spaceinvaders`."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dataset_tools.agc_games import default_actions
from dataset_tools.agc_layout import ALE_ACTION_IDS, read_actors, read_frozen, trajectory_path
from dataset_tools.agc_parser import read_trajectory
from lerobot_swinplus.game import baseline_cache, life_ends
from lerobot_swinplus.game.expert import RewardLookahead, game_task, play_expert_episode, play_random_episode
from lerobot_swinplus.game.expert.episodes import make_env
from lerobot_swinplus.game.expert.reward_lookahead import LIFE_PENALTY, LookaheadSettings
from lerobot_swinplus.game.record_cli import main as record_main
from lerobot_swinplus.game.recorder import record
from lerobot_swinplus.jobs.games import GAMES, for_game
from lerobot_swinplus.jobs.recipes import SCALES

BIN = Path(sys.executable).parent
SI = "spaceinvaders"


@pytest.mark.parametrize(("game", "steps"), [("spaceinvaders", 150), ("qbert", 150), ("pinball", 300)])
def test_the_look_ahead_outscores_a_random_agent(game: str, steps: int) -> None:
    """On the same seed and over the same number of decisions, under the evaluation protocol (seed 0:
    Space Invaders 110 against 5, Q*bert 625 against 0, Video Pinball 7,103 against 701)."""
    expert = play_expert_episode(0, max_episode_steps=steps, game=game)["score"]
    random = play_random_episode(0, max_episode_steps=steps, game=game)["score"]
    assert expert > 1.5 * random + 50, (expert, random)


def test_a_frozen_board_gets_no_label() -> None:
    """Space Invaders ignores every press for its first decisions: no label there; later there is one,
    a class of the game's set."""
    env = make_env(SI)
    env.reset(seed=0)
    planner = RewardLookahead(SI)
    assert planner.choose(env.ale) is None
    labels = []
    for _ in range(40):
        labels.append(planner.choose(env.ale))
        env.step(0)
    env.close()
    assert {label for label in labels if label is not None} <= set(range(len(default_actions(SI))))
    assert labels[-1] is not None


def test_a_press_with_another_press_effect_is_labelled_as_that_press() -> None:
    """At Space Invaders' left wall LEFT does what NOOP does and LEFTFIRE what FIRE does."""
    env = make_env(SI)
    env.reset(seed=0)
    names = default_actions(SI)
    for _ in range(120):
        env.step(names.index("LEFT"))
    planner = RewardLookahead(SI)
    assert planner.press_values(env.ale) is not None
    env.close()
    same = {names[k]: names[j] for k, j in enumerate(planner.same_effect)}
    assert same == {"NOOP": "NOOP", "FIRE": "FIRE", "RIGHT": "RIGHT", "LEFT": "NOOP"} | {
        "RIGHTFIRE": "RIGHTFIRE",
        "LEFTFIRE": "FIRE",
    }


def test_q_bert_presses_once_and_waits() -> None:
    """Q*bert's rollouts press once and then NOOP (a held direction repeats the jump): on the top cube,
    UP and LEFT jump off the pyramid, and RIGHT and DOWN colour one cube (25 points, discounted); held
    for the whole look-ahead, they colour two."""
    env = make_env("qbert")
    env.reset(seed=0)
    for _ in range(40):  # the first board where the presses differ
        env.step(0)
    once, held = RewardLookahead("qbert"), RewardLookahead("qbert")
    held.settings = dataclasses.replace(held.settings, press=None)
    names = default_actions("qbert")
    pressed = dict(zip(names, once.press_values(env.ale), strict=True))
    kept = dict(zip(names, held.press_values(env.ale), strict=True))
    env.close()
    assert pressed["UP"] == pressed["LEFT"] == kept["UP"] == -LIFE_PENALTY
    assert 0 < pressed["RIGHT"] == pressed["DOWN"] < 25 < kept["RIGHT"] == kept["DOWN"] < 50


def test_video_pinball_launches_the_ball_with_a_press_pair() -> None:
    """On the plunger board no press scores within the look-ahead (all tie at 0) and NOOP waits for
    ever: the expert searches press pairs and plays DOWN (pull the plunger), then a FIRE press (let it
    go), and the ball scores within the wait horizon."""
    env = make_env("pinball")
    env.reset(seed=0)
    expert = RewardLookahead("pinball")
    names = default_actions("pinball")
    assert not expert.press_values(env.ale).any()
    presses = []
    for _ in range(2):
        presses.append(names[expert.choose(env.ale)])
        env.step(names.index(presses[-1]))
    score = sum(env.step(0)[1] for _ in range(expert.settings.wait_horizon))
    assert presses[0] == "DOWN" and "FIRE" in presses[1], presses
    assert score > 0
    # Where another press than the pair's first was made (DAgger), the second is not played: plan again.
    env.reset(seed=0)
    expert.reset(0)
    assert names[expert.choose(env.ale)] == "DOWN"
    env.step(names.index("NOOP"))
    assert names[expert.choose(env.ale)] == "DOWN"
    env.close()


@pytest.mark.parametrize("stall", [True, False])
def test_a_tilted_table_lets_the_ball_go(stall: bool) -> None:
    """Nudged 40 times in a row, Video Pinball's table tilts: the ball scores nothing more, and nudges
    keep it bouncing. With the stalled-life rule the expert lets it drain (within 100 decisions); with
    the rule off it keeps the ball for 200 decisions at 0 points."""
    env = make_env("pinball")
    env.reset(seed=0)
    names = default_actions("pinball")
    for press in ["DOWN", "FIRE"] + ["NOOP"] * 30 + ["UPFIRE"] * 40:
        env.step(names.index(press))
    expert = RewardLookahead("pinball")
    if not stall:
        expert._stalled = lambda *args: False
    lives, lost_at, score = env.ale.lives(), None, 0.0
    for t in range(200 if not stall else 100):
        label = expert.choose(env.ale)
        score += env.step(0 if label is None else label)[1]
        if env.ale.lives() < lives:
            lost_at = t
            break
    env.close()
    assert score == 0
    assert (lost_at is not None) == stall, lost_at


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("hold", {"hold": 0}),
        ("ties", {"ties": "sometimes"}),
        ("press", {"press": 17}),
        ("wait_horizon", {"wait_horizon": 16}),
    ],
)
def test_look_ahead_settings_name_the_bad_field(field: str, kwargs: dict) -> None:
    with pytest.raises(ValueError, match=field):
        LookaheadSettings(**{"hold": 16, **kwargs})


@pytest.fixture(scope="module")
def si_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("si")
    (summary,) = record(SI, 1, root, seed=0, max_steps=80, noise=0.2, progress=False)
    return root, summary


def test_recorded_space_invaders_converts_with_its_classes_and_marks(
    si_recording: tuple[Path, dict], tmp_path: Path
) -> None:
    """NOOP is a class here, so a frozen board is marked in the actors file, not by its press: every
    marked decision and the last row (no decision) are dropped, every other one is a frame labelled
    with its row's press, and the episode ends on `next.done`."""
    from lerobot.datasets import LeRobotDataset

    from dataset_tools.agc_to_lerobot import convert

    root, s = si_recording
    frozen = read_frozen(root, SI, 0)
    actors, _ = read_actors(root, SI, 0)
    assert len(frozen) == len(actors) == 80 and s["frozen"] == int(frozen.sum()) > 0
    traj = read_trajectory(trajectory_path(root, SI, 0))
    kept = [k for k in range(80) if not frozen[k]]
    summary = convert(root, SI, tmp_path / "ds", workers=1)
    assert summary["actions"] == list(default_actions(SI))
    assert summary["frames"]["kept"] == len(kept) == s["training_frames"]
    assert summary["frames"]["dropped"]["frozen_board"] == s["frozen"] + 1  # + the final state's row
    ds = LeRobotDataset("local/spaceinvaders", root=tmp_path / "ds")
    names = default_actions(SI)
    for i, k in enumerate(kept):
        assert names[int(ds[i]["action"].reshape(-1)[0])] == _name(int(traj.action[k])), f"frame {i}"
    done = [bool(ds[i]["next.done"]) for i in range(len(kept))]
    assert done[-1] and not any(done[:-1])
    assert sum(float(ds[i]["next.reward"]) for i in range(len(kept))) == s["score"]


def test_lerobot_doctor_finds_nothing_but_the_missing_state(
    si_recording: tuple[Path, dict], tmp_path: Path
) -> None:
    """lerobot-doctor (a third-party checker of LeRobot datasets) on a converted recording: every check
    that does not depend on the episodes' length passes (`next.done` has variance: the episode ends),
    and training readiness warns only that there are no state features (Atari has pixels only)."""
    from dataset_tools.agc_to_lerobot import convert

    root, _ = si_recording
    convert(root, SI, tmp_path / "ds", workers=1)
    checks = "metadata,temporal,videos,statistics,consistency,training,anomalies,portability"
    proc = subprocess.run(
        [str(BIN / "lerobot-doctor"), "check", str(tmp_path / "ds"), "--json", "--checks", checks],
        capture_output=True,
        text=True,
    )
    report = json.loads(proc.stdout)
    warned = {
        c["name"]: [m["message"] for m in c["messages"] if m["severity"] != "PASS"]
        for c in report["checks"]
        if c["severity"] != "PASS"
    }
    assert len(report["checks"]) == len(checks.split(","))
    assert list(warned) == ["Training Readiness"], warned
    assert all("no state features" in m for m in warned["Training Readiness"]), warned


def _name(ale_id: int) -> str:
    return next(n for n, i in ALE_ACTION_IDS.items() if i == ale_id)


def test_agc_record_refuses_games_without_an_expert(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for game, says in (("revenge", "no expert plays 'revenge'"), ("tetris", "the AGC games are mspacman")):
        assert record_main(["--game", game, "--episodes", "1", "--output", str(tmp_path / game)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and says in err, err
        assert not (tmp_path / game).exists()


def test_lives_come_from_ale_in_every_game() -> None:
    log = {
        "lives": np.array([3, 3, 3, 2, 2, 2, 2, 1]),
        "rewards": np.array([0, 10, 5, 0, 0, 20, 0, 0], dtype=float),
    }
    ends = life_ends.lives_lost(log)
    assert [(e["decision"], e["lived"], e["points"]) for e in ends] == [(3, 3, 15.0), (7, 4, 20.0)]
    summary = life_ends.summarise({1000: {**log, "finished": True}}, SI)
    assert summary["lives_lost"] == 2 and summary["thresholds"] is None
    assert summary["causes"][life_ends.LOST]["median_points"] == 17.5


def test_baseline_keys_name_the_game() -> None:
    parts = baseline_cache.key_parts("random", 1000, {"game": SI})
    assert parts["env"]["task"] == game_task(SI) == "SpaceInvaders-v5"
    assert parts["env"]["action_names"] == list(default_actions(SI))
    assert baseline_cache.key_of(parts) != baseline_cache.key_of(baseline_cache.key_parts("random", 1000, {}))


def test_an_unknown_game_gets_one_line_listing_the_five(tmp_path: Path) -> None:
    proc = subprocess.run(
        [str(BIN / "swinplus-pipeline"), "--game", "pong", "--output", str(tmp_path / "run")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0 and not (tmp_path / "run").exists()
    (line,) = proc.stderr.strip().splitlines()
    assert all(g in line for g in GAMES), line


@pytest.mark.parametrize(("game", "says"), [("pong", "the AGC games are"), ("revenge", "no expert plays it")])
def test_table4_refuses_a_game_it_cannot_play(game: str, says: str, tmp_path: Path) -> None:
    """Table 4 plays the expert beside every checkpoint: a game needs one, whatever the dataset."""
    cmd = [str(BIN / "swinplus-table4"), "--game", game, "--output", str(tmp_path / "t4")]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode != 0 and not (tmp_path / "t4").exists()
    (line,) = proc.stderr.strip().splitlines()
    assert says in line, line


def test_main_job_plays_space_invaders(tmp_path: Path) -> None:
    """`--game spaceinvaders` on a tiny budget: recorded by its expert, trained on its six classes and
    played as SpaceInvaders-v5 beside the random agent and the expert on the same seeds."""
    out = tmp_path / "run"
    cmd = [str(BIN / "swinplus-pipeline"), "--game", SI, "--output", str(out), "--scale", "tiny"]
    cmd += ["--eval-episodes", "2", "--eval-batch-size", "2", "--max-episode-steps", "60", "--steps", "4"]
    cmd += ["--dagger-rounds", "0", "--onpolicy-episodes", "1"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads((out / "report.json").read_text())
    assert "SpaceInvaders-v5" in info["protocol"] and "Space Invaders" in info["anchors"]
    assert "--env.task=SpaceInvaders-v5" in (out / "logs" / "eval.log").read_text().splitlines()[0]
    ckpt = out / info["checkpoint"]
    assert json.loads((ckpt / "config.json").read_text())["action_names"] == list(default_actions(SI))
    assert info["watch"]["action_names"] == list(default_actions(SI))
    assert len(info["per_episode"]["random"]) == 2 and len(info["per_episode"]["expert"]) == 2
    assert info["onpolicy"]["policy_labelled"] > 0


def test_each_game_fits_the_default_scale_to_its_expert() -> None:
    """The look-ahead games record capped episodes; Video Pinball's (twice as slow a decision) fewer,
    shorter ones and fewer on-policy games. Ms. Pac-Man keeps the scale's, and so does every game at the
    long scale but for the cap."""
    default, long = SCALES["default"], SCALES["long"]
    assert for_game(default, "default", GAMES["mspacman"]) == default
    pinball = for_game(default, "default", GAMES["pinball"])
    assert (pinball.episodes, pinball.record_max_steps, pinball.onpolicy_episodes) == (8, 600, 2)
    si = for_game(default, "default", GAMES[SI])
    assert (si.episodes, si.record_max_steps, si.onpolicy_episodes) == (12, 1000, default.onpolicy_episodes)
    assert si.policy_args == default.policy_args
    pinball_long = for_game(long, "long", GAMES["pinball"])
    assert (pinball_long.episodes, pinball_long.onpolicy_episodes) == (long.episodes, long.onpolicy_episodes)


def test_video_pinball_trains_a_sampling_policy_unless_the_command_line_says_otherwise() -> None:
    """Video Pinball's jobs add `--policy.action_selection=sample` to the recipe's flags (by argmax its
    policy held one press on a board that stood still); a `--policy.action_selection` of the command
    line replaces it, and the other games keep the recipe's flags."""
    from lerobot_swinplus.jobs.pipeline.cli import parse_args, recipe_from

    flags = recipe_from(parse_args(["--game", "pinball"])).policy_args
    assert "--policy.action_selection=sample" in flags
    assert set(SCALES["default"].policy_args) < set(flags)
    chosen = recipe_from(parse_args(["--game", "pinball", "--policy.action_selection=argmax"])).policy_args
    assert [f for f in chosen if f.startswith("--policy.action_selection")] == [
        "--policy.action_selection=argmax"
    ]
    assert recipe_from(parse_args(["--game", "qbert"])).policy_args == SCALES["default"].policy_args


def test_video_pinball_games_are_cut_unless_the_flag_says_otherwise() -> None:
    """A policy that never launches the ball plays until ALE's cap: the job cuts its evaluation games
    (and the random agent's) at `eval_max_steps` by default; an explicit `--max-episode-steps` wins, and
    the other games play to game over."""
    from lerobot_swinplus.jobs.pipeline.cli import parse_args

    assert parse_args(["--game", "pinball"]).max_episode_steps == GAMES["pinball"].eval_max_steps == 4000
    assert parse_args(["--game", "pinball", "--max-episode-steps", "50"]).max_episode_steps == 50
    assert parse_args(["--game", SI]).max_episode_steps is None
    assert parse_args([]).max_episode_steps is None
