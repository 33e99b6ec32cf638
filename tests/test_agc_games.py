"""agc-to-lerobot serves every AGC game: each game's default classes are its own action set, each of
the 18 presses is labelled with its effect in that game, the last frame of every episode has
`next.done`, and a dataset frame is one env decision by default (docs/dataset.md)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from agc_fixtures import make_agc_root, source_of

from dataset_tools.agc_actions import DROPPED, ActionSet, effect, ignored_components
from dataset_tools.agc_games import default_actions, game_action_set, minimal_actions
from dataset_tools.agc_layout import (
    ALE_ACTION_IDS,
    ALE_ACTION_NAMES,
    PAPER_ACTIONS,
    AgcRow,
    format_rows,
    trajectory_path,
    write_actors,
)
from dataset_tools.agc_spacing import ENV_FRAMESKIP
from dataset_tools.agc_to_lerobot import build_parser, convert, main

NEW_GAMES = ("spaceinvaders", "qbert", "pinball", "revenge")

# ALE's minimal action sets, in ALE's order; Ms. Pac-Man keeps the paper's four (Table 2).
DEFAULT_SETS = {
    "mspacman": ("UP", "RIGHT", "LEFT", "DOWN"),
    "spaceinvaders": ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE"),
    "qbert": ("NOOP", "FIRE", "UP", "RIGHT", "LEFT", "DOWN"),
    "pinball": ("NOOP", "FIRE", "UP", "RIGHT", "LEFT", "DOWN", "UPFIRE", "RIGHTFIRE", "LEFTFIRE"),
    "revenge": ALE_ACTION_NAMES,
}
_DIAGONALS = {"UPRIGHT": None, "UPLEFT": None, "DOWNRIGHT": None, "DOWNLEFT": None}
_DIAGONAL_FIRES = {"UPRIGHTFIRE": None, "UPLEFTFIRE": None, "DOWNRIGHTFIRE": None, "DOWNLEFTFIRE": None}
# Each press's label under the default set, written out by hand from the rule: a press not listed is
# its own class, None drops its frame.
LABELS: dict[str, dict[str, str | None]] = {
    "mspacman": {
        "NOOP": None,
        "FIRE": None,
        **_DIAGONALS,
        "UPFIRE": "UP",
        "RIGHTFIRE": "RIGHT",
        "LEFTFIRE": "LEFT",
        "DOWNFIRE": "DOWN",
        **_DIAGONAL_FIRES,
    },
    "spaceinvaders": {  # UP and DOWN do nothing in Space Invaders: they are dropped from the press
        "UP": "NOOP",
        "DOWN": "NOOP",
        "UPRIGHT": "RIGHT",
        "UPLEFT": "LEFT",
        "DOWNRIGHT": "RIGHT",
        "DOWNLEFT": "LEFT",
        "UPFIRE": "FIRE",
        "DOWNFIRE": "FIRE",
        "UPRIGHTFIRE": "RIGHTFIRE",
        "UPLEFTFIRE": "LEFTFIRE",
        "DOWNRIGHTFIRE": "RIGHTFIRE",
        "DOWNLEFTFIRE": "LEFTFIRE",
    },
    # A diagonal is no direction in Q*bert and Video Pinball, whose minimal sets have none.
    "qbert": {
        **dict.fromkeys(_DIAGONALS, "NOOP"),
        "UPFIRE": "UP",
        "RIGHTFIRE": "RIGHT",
        "LEFTFIRE": "LEFT",
        "DOWNFIRE": "DOWN",
        **dict.fromkeys(_DIAGONAL_FIRES, "FIRE"),
    },
    "pinball": {
        **dict.fromkeys(_DIAGONALS, "NOOP"),
        "DOWNFIRE": "DOWN",
        **dict.fromkeys(_DIAGONAL_FIRES, "FIRE"),
    },
    "revenge": {},
}


def label_of(game: str, press: str) -> str | None:
    return LABELS[game].get(press, press)


def paper_rule(names: tuple[str, ...], press: str) -> str | None:
    """The converter's Ms. Pac-Man rule before per-game sets: the press, else a FIRE variant's
    direction (`FIRE` -> `NOOP`), else dropped."""
    base = "NOOP" if press == "FIRE" else press.removesuffix("FIRE") if press.endswith("FIRE") else None
    return press if press in names else base if base in names else None


def test_default_sets_are_the_games_own() -> None:
    for game, names in DEFAULT_SETS.items():
        assert default_actions(game) == names, game
        assert game == "mspacman" or minimal_actions(game) == names, game
    assert default_actions("mspacman") == PAPER_ACTIONS
    assert {g: sorted(ignored_components(minimal_actions(g))) for g in DEFAULT_SETS} == {
        "mspacman": ["fire"],
        "spaceinvaders": ["diagonal", "vertical"],
        "qbert": ["diagonal"],
        "pinball": ["diagonal"],
        "revenge": [],
    }


@pytest.mark.parametrize("game", list(DEFAULT_SETS))
def test_each_press_is_labelled_with_its_effect(game: str) -> None:
    acts = game_action_set(game)
    for ale_id, press in enumerate(ALE_ACTION_NAMES):
        assert acts.label(ale_id) == label_of(game, press), f"{game} {press}"
        rule = "dropped" if label_of(game, press) is None else "kept" if press in acts.names else "mapped"
        assert acts.rules[ale_id] == rule, f"{game} {press}"


def test_mspacman_labels_every_press_as_before_under_any_set() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        names = tuple(rng.choice(ALE_ACTION_NAMES, size=int(rng.integers(1, 19)), replace=False))
        acts = game_action_set("mspacman", names)
        assert [acts.label(i) for i in range(18)] == [paper_rule(names, p) for p in ALE_ACTION_NAMES]
        assert acts.table.tolist() == ActionSet(names).table.tolist(), "as without a game"


def _columns(out: Path) -> dict[str, list]:
    """The dataset's parquet columns, `observation.image` decoded to RGB arrays."""
    import pyarrow.parquet as pq

    files = sorted((out / "data").rglob("*.parquet"))
    cols: dict[str, list] = {}
    for f in files:
        for k, v in pq.read_table(f).to_pydict().items():
            cols.setdefault(k, []).extend(v)
    cols["observation.image"] = [
        cv2.imdecode(np.frombuffer(im["bytes"], np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
        for im in cols["observation.image"]
    ]
    return {k: [np.ravel(x)[0] if k != "observation.image" else x for x in v] for k, v in cols.items()}


def _episodes(cols: dict[str, list]) -> dict[int, list[int]]:
    eps: dict[int, list[int]] = {}
    for i, ep in enumerate(cols["episode_index"]):
        eps.setdefault(int(ep), []).append(i)
    return eps


def _check_episodes(cols: dict[str, list], root: Path, game: str, names, stride: int, label) -> None:
    """Frame by frame against the source rows: kept rows, labels, images, next.done, reward sums."""
    src = source_of(root)
    for ep, idx in _episodes(cols).items():
        traj = src[sorted(src)[ep]]
        rows = traj.rows
        candidates = range(0, len(rows), stride)
        kept = [j for j in candidates if label(ALE_ACTION_NAMES[rows[j].action]) is not None]
        assert [int(cols["agc_frame"][i]) for i in idx] == kept, f"{game} episode {ep}: kept rows"
        for i, j in zip(idx, kept, strict=True):
            press = ALE_ACTION_NAMES[rows[j].action]
            assert int(cols["agc_action"][i]) == rows[j].action
            assert names[int(cols["action"][i])] == label(press), f"{game} frame {j}: {press}"
            assert np.array_equal(cols["observation.image"][i], traj.frames[j]), f"{game} frame {j}"
        # Row k's reward and terminal belong to the last kept row before k (the first kept row for the
        # rows up to it); the last frame ends the episode.
        owner = [max((j for j in kept if j < k), default=kept[0]) for k in range(len(rows))]
        owned = {j: [r for k, r in enumerate(rows) if owner[k] == j] for j in kept}
        done = [bool(cols["next.done"][i]) for i in idx]
        assert done[-1], f"{game} episode {ep}: the last frame has next.done"
        assert done == [j == kept[-1] or any(r.terminal for r in owned[j]) for j in kept]
        assert [float(cols["next.reward"][i]) for i in idx] == [sum(r.reward for r in owned[j]) for j in kept]
        assert sum(float(cols["next.reward"][i]) for i in idx) == sum(r.reward for r in rows), "the score"


@pytest.mark.parametrize("game", NEW_GAMES)
def test_a_game_converts_with_its_own_set_and_labels(game: str, tmp_path: Path, capsys) -> None:
    root = make_agc_root(tmp_path, n_traj=2, n_frames=64, game=game)
    out = tmp_path / "ds"
    args = [str(root), "--game", game, "--output", str(out), "--stride", "4", "--workers", "0"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)  # the JSON summary the CLI prints
    info = json.loads((out / "meta" / "info.json").read_text())
    names = info["features"]["action"]["names"]
    assert names == list(DEFAULT_SETS[game]) == summary["actions"] and info["fps"] == 15
    _check_episodes(_columns(out), root, game, names, 4, lambda p: label_of(game, p))

    # The summary, per press: its label and rule, and the stride candidates that had it.
    candidates = [r.action for t in source_of(root).values() for r in t.rows[::4]]
    assert len(set(candidates)) == 18, "the fixture presses every one of the 18 ids on a kept row"
    for ale_id, press in enumerate(ALE_ACTION_NAMES):
        label = label_of(game, press)
        rule = "dropped" if label is None else "kept" if label == press else "mapped"
        got = summary["presses"][press]
        assert got == {"rule": rule, "label": label, "frames": candidates.count(ale_id)}, press
    dropped = {
        p: v["frames"] for p, v in summary["presses"].items() if v["rule"] == "dropped" and v["frames"]
    }
    assert summary["dropped_actions"] == dropped
    assert summary["frames"]["dropped"]["action_outside_set"] == sum(dropped.values())
    if game == "spaceinvaders":  # a press the game ignores in part keeps its frame, as its effect
        upfire = summary["presses"]["UPFIRE"]
        assert (upfire["rule"], upfire["label"]) == ("mapped", "FIRE") and upfire["frames"] >= 1
        assert summary["frames"]["dropped"]["action_outside_set"] == 0


def _set_last_row(root: Path, game: str, traj_id: int, action: int, terminal: bool) -> None:
    """Rewrite a fixture trajectory's last row (in the file and in `source_of`)."""
    rows = source_of(root)[traj_id].rows
    last = rows[-1]
    rows[-1] = AgcRow(last.frame, last.reward, last.score, terminal, action)
    trajectory_path(root, game, traj_id).write_text(format_rows(traj_id, rows))


def test_every_episode_ends_with_done(tmp_path: Path) -> None:
    """A player who quit (no terminal) and a game over whose last row is dropped both end with
    next.done True on the last kept frame; the rewards still sum to the score."""
    root = make_agc_root(tmp_path, n_traj=2, n_frames=41, game="qbert", terminal_last=False)
    _set_last_row(root, "qbert", 2, ALE_ACTION_IDS["UPLEFT"], terminal=True)  # row 40: a stride row
    summary = convert(root, "qbert", tmp_path / "ds", workers=0)
    assert summary["stride"] == 4 and summary["source"] == "release"
    names = DEFAULT_SETS["qbert"]
    _check_episodes(_columns(tmp_path / "ds"), root, "qbert", names, 4, lambda p: label_of("qbert", p))
    assert summary["presses"]["UPLEFT"]["frames"] >= 1


def _as_recording(root: Path, game: str = "mspacman") -> None:
    """Give a fixture root what agc-record writes beside the layout (actors/<game>/<id>.csv, one row
    per decision: all rows but the last, none frozen), and the recorder's last row: the final state,
    NOOP, game over."""
    for tid, traj in source_of(root).items():
        _set_last_row(root, game, tid, ALE_ACTION_IDS["NOOP"], terminal=True)
        write_actors(root, game, tid, [(r.frame, "expert", r.action, False) for r in traj.rows[:-1]])


def test_the_spacing_is_the_envs_decision() -> None:
    from lerobot_swinplus.game.atari_env import DEFAULT_FRAMESKIP

    assert ENV_FRAMESKIP == DEFAULT_FRAMESKIP


def _job_convert_args(root: Path, out: Path, release: bool) -> list[str]:
    from lerobot_swinplus.jobs.pipeline.record_stages import convert_command

    cmd = convert_command(root, out, agc_release=release)
    return [*cmd[1:], "--workers", "0"]


def test_recordings_keep_one_row_per_decision_and_the_jobs_flags_give_one_frame_per_decision(
    tmp_path: Path, capsys, caplog
) -> None:
    rec = make_agc_root(tmp_path / "rec", n_traj=2, n_frames=30)
    _as_recording(rec)
    args = _job_convert_args(rec, tmp_path / "rec_ds", release=False)
    assert build_parser().parse_args(args).stride is None, "the job passes no --stride for its recordings"
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["source"], summary["stride"], summary["fps"], summary["warnings"]) == (
        "recording",
        1,
        15,
        [],
    )
    cols = _columns(tmp_path / "rec_ds")
    _check_episodes(cols, rec, "mspacman", PAPER_ACTIONS, 1, lambda p: paper_rule(PAPER_ACTIONS, p))
    assert convert(rec, "mspacman", tmp_path / "rec_default", workers=0)["fps"] == 15  # without --fps too

    rel = make_agc_root(tmp_path / "rel", n_traj=2, n_frames=30)
    assert main(_job_convert_args(rel, tmp_path / "rel_ds", release=True)) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["source"], summary["stride"], summary["fps"], summary["warnings"]) == (
        "release",
        4,
        15,
        [],
    )
    assert not [r for r in caplog.records if "NOT ONE FRAME PER DECISION" in r.getMessage()]

    summary = convert(rec, "mspacman", tmp_path / "rec3", stride=3, workers=0)
    (line,) = summary["warnings"]
    assert "--stride 3 on this recording gives one dataset frame per 3 env decisions" in line
    assert summary["fps"] == 5


@pytest.mark.parametrize("stride", [4, 1])
def test_mspacman_default_conversion_labels_as_before(stride: int, tmp_path: Path) -> None:
    root = make_agc_root(tmp_path, n_traj=2, n_frames=40)
    summary = convert(root, "mspacman", tmp_path / "ds", stride=stride, workers=0)
    assert summary["actions"] == list(PAPER_ACTIONS)
    cols = _columns(tmp_path / "ds")
    _check_episodes(cols, root, "mspacman", PAPER_ACTIONS, stride, lambda p: paper_rule(PAPER_ACTIONS, p))
    assert DROPPED in game_action_set("mspacman").table  # NOOP, FIRE and the diagonals still go


@pytest.mark.parametrize("game", ["spaceinvaders", "qbert", "pinball"])
def test_a_mapped_press_does_in_the_emulator_what_its_label_does(game: str) -> None:
    """The rule's claim, replayed in ALE: from states of random play, a press mapped onto another
    class of the game's own set gives the next 8 frames exactly as that class does: the same RAM, or
    (Space Invaders keeps the raw stick in RAM) the same screens."""
    import ale_py
    from ale_py import roms

    from dataset_tools.agc_games import rom_id

    ale = ale_py.ALEInterface()
    ale.setInt("random_seed", 0)
    ale.setFloat("repeat_action_probability", 0.0)
    ale.loadROM(str(roms.get_rom_path(rom_id(game))))
    minimal = list(ale.getMinimalActionSet())
    rng = np.random.default_rng(0)
    states = []
    for t in range(600):
        press = minimal[rng.integers(len(minimal))]
        for _ in range(4):
            ale.act(press)
        if ale.game_over():
            ale.reset_game()
        if t % 20 == 19:
            states.append(ale.cloneState())

    def after(state: ale_py.ALEState, press: ale_py.Action) -> tuple[np.ndarray, np.ndarray]:
        """The RAM and the screens of the 8 frames after `press` from `state`."""
        ale.restoreState(state)
        ram, screens = [], []
        for _ in range(8):
            ale.act(press)
            ram.append(ale.getRAM().copy())
            screens.append(ale.getScreenRGB().copy())
        return np.concatenate(ram), np.stack(screens)

    acts, legal = game_action_set(game), list(ale.getLegalActionSet())
    # Rule 2's mappings (the press minus what the game ignores); rule 3's FIRE fold is a convention.
    mapped = [
        i
        for i in range(18)
        if acts.rules[i] == "mapped" and effect(ALE_ACTION_NAMES[i], acts.ignored) == acts.label(i)
    ]
    assert len(mapped) >= 8
    for ale_id in mapped:
        label = legal[ALE_ACTION_IDS[acts.label(ale_id)]]
        for state in states:
            (ram, screens), (label_ram, label_screens) = after(state, legal[ale_id]), after(state, label)
            same = np.array_equal(ram, label_ram) or np.array_equal(screens, label_screens)
            assert same, f"{game}: {ALE_ACTION_NAMES[ale_id]} -> {acts.label(ale_id)}"
