"""agc-to-lerobot end to end: round trips through LeRobotDataset, quirks, bad input, atomic output."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from agc_fixtures import ABSURD_SCORE, SourceTrajectory, make_agc_root, source_of

from dataset_tools import agc_to_lerobot
from dataset_tools.agc_actions import DROPPED, ActionSet
from dataset_tools.agc_games import game_action_set
from dataset_tools.agc_layout import ALE_ACTION_NAMES, PAPER_ACTIONS, screens_dir, trajectory_path
from dataset_tools.agc_to_lerobot import convert, main

GAME = "mspacman"
STRIDE = 4  # a release's default: one dataset frame per env decision


def _expected(src: SourceTrajectory, actions: ActionSet, stride: int = STRIDE) -> list[dict]:
    """What each dataset frame must hold, from the rows the fixture wrote (docs/dataset.md rules):
    a kept row's reward and terminal are those of the rows after it up to the next kept row (the
    first kept row also takes the rows before it), and the last frame ends the episode."""
    rows = src.rows[: len(src.frames)]  # rows without a screen are truncated
    reward = [0 if (r.reward < 0 or r.score >= 1_000_000) else r.reward for r in rows]
    kept = [j for j in range(0, len(rows), stride) if actions.table[rows[j].action] != DROPPED]
    out = []
    for i, j in enumerate(kept):
        lo = 0 if i == 0 else j + 1
        hi = kept[i + 1] if i + 1 < len(kept) else len(rows) - 1
        out.append(
            {
                "image": src.frames[j],
                "action": int(actions.table[rows[j].action]),
                "agc_action": rows[j].action,
                "agc_frame": j,
                "reward": float(sum(reward[lo : hi + 1])),
                "done": i == len(kept) - 1 or any(r.terminal for r in rows[lo : hi + 1]),
            }
        )
    return out


def _meant(ale_name: str, names: list[str]) -> str:
    """The action name a source action stands for: itself, or for a FIRE variant its direction."""
    if ale_name in names:
        return ale_name
    return "NOOP" if ale_name == "FIRE" else ale_name.removesuffix("FIRE")


def _load(out: Path, repo_id: str = f"local/agc_{GAME}", **kw):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=out, **kw)


def _assert_round_trip(ds, root: Path, actions=PAPER_ACTIONS, stride: int = STRIDE, ids=None, exact=True):
    acts = game_action_set(GAME, actions)
    src = source_of(root)
    ids = list(src) if ids is None else ids
    expected = [(e, ep) for ep, tid in enumerate(ids) for e in _expected(src[tid], acts, stride)]
    assert len(ds) == len(expected) and ds.num_episodes == len(ids)
    names = ds.features["action"]["names"]
    assert names == list(actions)
    for i, (e, ep) in enumerate(expected):
        item = ds[i]
        img = (item["observation.image"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        if exact:
            assert np.array_equal(img, e["image"]), f"frame {i} (AGC frame {e['agc_frame']}) differs"
        else:  # lossy video: close on average
            assert np.abs(img.astype(int) - e["image"]).mean() < 8
        assert names[int(item["action"])] == _meant(ALE_ACTION_NAMES[e["agc_action"]], names)
        assert int(item["action"]) == e["action"]
        assert int(item["agc_action"]) == e["agc_action"]
        assert int(item["agc_frame"]) == e["agc_frame"]
        assert float(item["next.reward"]) == e["reward"]
        assert bool(item["next.done"]) == e["done"]
        assert int(item["episode_index"]) == ep
        assert item["task"] == GAME
    return expected


def _tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        h.update(str(p.relative_to(root)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def test_v2_round_trip_features_and_summary(tmp_path):
    root = make_agc_root(tmp_path, n_traj=2, n_frames=40, ids=[10, 3])
    out = tmp_path / "ds"
    digest = _tree_digest(root)
    summary = convert(root, GAME, out, workers=0)
    assert _tree_digest(root) == digest, "the input is never modified"

    ds = _load(out)
    assert ds.fps == 15
    defaults = ("timestamp", "frame_index", "episode_index", "index", "task_index")
    feats = {k: {**v, "shape": tuple(v["shape"])} for k, v in ds.features.items() if k not in defaults}
    assert feats == {
        "observation.image": {
            "dtype": "image",
            "shape": (210, 160, 3),
            "names": ["height", "width", "channel"],
        },
        "action": {"dtype": "int64", "shape": (1,), "names": ["UP", "RIGHT", "LEFT", "DOWN"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "agc_frame": {"dtype": "int64", "shape": (1,), "names": None},
        "agc_action": {"dtype": "int64", "shape": (1,), "names": None},
    }
    expected = _assert_round_trip(ds, root, ids=[3, 10])  # ascending trajectory ids

    # The summary matches the source.
    src = source_of(root)
    acts = ActionSet(PAPER_ACTIONS)
    candidates = [r for t in (3, 10) for r in src[t].rows[::STRIDE]]
    dropped = [r for r in candidates if acts.table[r.action] == DROPPED]
    assert summary["trajectories"] == {
        "found": 2,
        "read": 2,
        "converted": 2,
        "skipped": {"min_score": 0, "no_kept_frames": 0},
        "ids": [3, 10],
    }
    assert summary["frames"] == {
        "read": 80,
        "kept": len(expected),
        "dropped": {
            "rows_without_screen": 0,
            "min_score": 0,
            "stride": 80 - len(candidates),
            "frozen_board": 0,
            "action_outside_set": len(dropped),
        },
    }
    hist = {n: sum(1 for e, _ in expected if e["action"] == i) for i, n in enumerate(PAPER_ACTIONS)}
    assert summary["action_histogram"] == hist
    assert sum(summary["dropped_actions"].values()) == len(dropped)
    # Per press: its label and how many stride candidates had it.
    for ale_id, name in enumerate(ALE_ACTION_NAMES):
        label = None if acts.table[ale_id] == DROPPED else PAPER_ACTIONS[acts.table[ale_id]]
        rule = "kept" if label == name else "dropped" if label is None else "mapped"
        n = sum(1 for r in candidates if r.action == ale_id)
        assert summary["presses"][name] == {"rule": rule, "label": label, "frames": n}, name
    assert summary["mapped"] == sum(1 for r in candidates if acts.mapped[r.action])
    assert summary["dialects"] == {"v1": 0, "v2": 2}
    scores = [sum(r.reward for r in src[t].rows) for t in (3, 10)]
    assert summary["scores"]["mean"] == pytest.approx(np.mean(scores))
    assert summary["scores"]["max"] == max(scores)
    assert summary["fps"] == 15 and summary["stride"] == STRIDE and summary["storage"] == "image"
    assert summary["source"] == "release" and summary["warnings"] == []
    on_disk = json.loads((out / "meta" / "agc_summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    # Image statistics are exact over all frames.
    stack = np.stack([e["image"] for e, _ in expected]).astype(np.float64) / 255
    assert np.allclose(ds.meta.stats["observation.image"]["mean"].ravel(), stack.mean(axis=(0, 1, 2)))
    assert np.allclose(ds.meta.stats["observation.image"]["max"].ravel(), stack.max(axis=(0, 1, 2)))
    assert not list(tmp_path.glob(".ds.partial-*")), "no temporary folder is left behind"


def test_v1_spaces_and_213px_screens_round_trip_bit_exact(tmp_path):
    root = make_agc_root(tmp_path, n_traj=2, n_frames=30, dialect="v1", spaces=True, tall_screens=True)
    summary = convert(root, GAME, tmp_path / "ds", workers=0)
    expected = _assert_round_trip(_load(tmp_path / "ds"), root)
    assert summary["dialects"] == {"v1": 2, "v2": 0}
    assert summary["repairs"]["screens_resized"] == len(expected) == summary["repairs"]["screens_reencoded"]


def test_worker_pool_gives_the_same_dataset(tmp_path):
    root = make_agc_root(tmp_path, n_traj=2, n_frames=30, dialect="v1")
    convert(root, GAME, tmp_path / "a", workers=0)
    convert(root, GAME, tmp_path / "b", workers=2)
    a, b = (pq_table(tmp_path / x) for x in "ab")
    assert a.equals(b)
    _assert_round_trip(_load(tmp_path / "b"), root)


def test_workers_that_cannot_start_fall_back_to_the_main_process(tmp_path, monkeypatch, caplog):
    import sys

    from dataset_tools import agc_pipeline

    root = make_agc_root(tmp_path, n_traj=2, n_frames=20)
    monkeypatch.setattr(agc_pipeline, "init_worker", sys.exit)  # every worker dies at start-up
    convert(root, GAME, tmp_path / "ds", workers=2)
    assert any("decoding in the main process" in r.getMessage() for r in caplog.records)
    _assert_round_trip(_load(tmp_path / "ds"), root)


def pq_table(out: Path):
    import pyarrow.parquet as pq

    return pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")


def _spacing_warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if "NOT ONE FRAME PER DECISION" in r.getMessage()]


def test_stride_fps_and_action_set(tmp_path, caplog):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=41)
    summary = convert(root, GAME, tmp_path / "s4", workers=0)  # a release: stride 4 by default
    ds = _load(tmp_path / "s4")
    assert ds.fps == 15 and summary["fps"] == 15 and summary["stride"] == 4
    exp = _assert_round_trip(ds, root, stride=4)
    assert all(e["agc_frame"] % 4 == 0 for e, _ in exp)
    assert summary["frames"]["dropped"]["stride"] == 41 - 11
    assert convert(root, GAME, tmp_path / "e4", stride=4, workers=0)["warnings"] == []
    assert _spacing_warnings(caplog) == [], "one frame per decision: no warning"

    # Another stride is the user's choice, with one loud warning line.
    summary = convert(root, GAME, tmp_path / "s1", stride=1, workers=0)
    assert _load(tmp_path / "s1").fps == 60
    _assert_round_trip(_load(tmp_path / "s1"), root, stride=1)
    (line,) = _spacing_warnings(caplog)
    assert "--stride 1 on this release gives 4 dataset frames per env decision" in line and "\n" not in line
    assert summary["warnings"] == [line]
    caplog.clear()
    convert(root, GAME, tmp_path / "s3", stride=3, fps=15, workers=0)
    assert _load(tmp_path / "s3").fps == 15
    assert len(_spacing_warnings(caplog)) == 1

    nine = ["NOOP", "UP", "RIGHT", "LEFT", "DOWN", "UPRIGHT", "UPLEFT", "DOWNRIGHT", "DOWNLEFT"]
    summary = convert(root, GAME, tmp_path / "a9", actions=nine, workers=0)
    _assert_round_trip(_load(tmp_path / "a9"), root, actions=nine)
    assert summary["frames"]["dropped"]["action_outside_set"] == 0, "FIRE folds onto NOOP, all ids kept"


def test_known_quirks_are_repaired_and_counted(tmp_path, caplog):
    root = make_agc_root(
        tmp_path, n_traj=2, n_frames=30, rows_without_screen=3, negative_first_reward=True, absurd_score=True
    )
    summary = convert(root, GAME, tmp_path / "ds", workers=0)
    _assert_round_trip(_load(tmp_path / "ds"), root)
    rep = summary["repairs"]
    assert rep["rows_without_screen"] == {"trajectories": 1, "rows": 3}
    assert rep["negative_reward"]["rows"] >= 1 and rep["absurd_score"]["rows"] == 1
    assert summary["frames"]["dropped"]["rows_without_screen"] == 3
    assert summary["frames"]["read"] == 63
    assert len(summary["warnings"]) >= 3 and all("1.txt" in w for w in summary["warnings"])
    assert any("truncated" in r.getMessage() for r in caplog.records)
    assert any(r.score == ABSURD_SCORE for r in source_of(root)[1].rows)


@pytest.mark.parametrize("quirk", ["rows_without_screen", "negative_first_reward", "absurd_score"])
def test_strict_turns_quirks_into_errors(tmp_path, capsys, quirk):
    root = make_agc_root(
        tmp_path, n_traj=1, n_frames=20, **{quirk: 2 if quirk == "rows_without_screen" else True}
    )
    rc = main([str(root), "--game", GAME, "--output", str(tmp_path / "ds"), "--strict", "--workers", "0"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"agc-to-lerobot: error: {trajectory_path(root, GAME, 1)}:")
    assert not (tmp_path / "ds").exists()


def test_selection_and_min_score(tmp_path):
    root = make_agc_root(tmp_path, n_traj=3, n_frames=30, ids=[2, 5, 9], zero_score=True)
    s = convert(root, GAME, tmp_path / "a", trajectories=[9, 2], workers=0)
    assert s["trajectories"]["ids"] == [9, 2] and s["trajectories"]["found"] == 3
    _assert_round_trip(_load(tmp_path / "a"), root, ids=[9, 2])
    s = convert(root, GAME, tmp_path / "b", max_trajectories=2, min_score=1, workers=0)
    assert s["trajectories"]["ids"] == [2, 5]
    s = convert(root, GAME, tmp_path / "c", min_score=1, workers=0)
    assert s["trajectories"]["skipped"]["min_score"] == 1 and s["trajectories"]["ids"] == [2, 5]
    assert s["frames"]["dropped"]["min_score"] == 30
    f = s["frames"]
    assert f["kept"] + sum(f["dropped"].values()) == f["read"] == 90


def test_cli_prints_summary_and_refuses_existing_output(tmp_path, capsys):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=20)
    out = tmp_path / "ds"
    args = [str(root), "--game", GAME, "--output", str(out), "--workers", "0", "--repo-id", "me/pac"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["repo_id"] == "me/pac" and summary["frames"]["kept"] == len(_load(out, "me/pac"))
    before = _tree_digest(out)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert (
        err.strip()
        == f"agc-to-lerobot: error: {out.absolute()}: output exists; pass --overwrite to replace it"
    )
    assert _tree_digest(out) == before
    assert main([*args, "--overwrite", "--stride", "2"]) == 0
    assert _load(out, "me/pac").fps == 30


def _break(root: Path, what: str) -> str:
    """Damage a fixture; returns the text the one-line error must contain."""
    t = trajectory_path(root, GAME, 1)
    lines = t.read_text().splitlines()
    s = screens_dir(root, GAME, 1)
    if what == "row":
        lines[6] = "4,0,0,0"
        t.write_text("\n".join(lines))
        return f"{t}:7: row"
    if what == "header":
        lines[1] = "frame;reward;score;terminal;action"
        t.write_text("\n".join(lines))
        return f"{t}:2: header"
    if what == "action":
        lines[5] = lines[5].rsplit(",", 1)[0] + ",42"
        t.write_text("\n".join(lines))
        return f"{t}:6: unknown action id 42"
    if what == "missing_screen":
        (s / "3.png").unlink()
        return f"{s / '3.png'}: screen missing (frame 3)"
    if what == "corrupt_screen":
        for k in range(20):  # every screen, so that a kept frame is hit whatever its action
            (s / f"{k}.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
        return f"{s}/"
    if what == "no_screens":
        for p in s.iterdir():
            p.unlink()
        return f"{s}: trajectory has 20 rows but no screens"
    raise AssertionError(what)


@pytest.mark.parametrize(
    ("what", "workers"),
    [
        ("row", 0),
        ("header", 0),
        ("action", 0),
        ("missing_screen", 0),
        ("no_screens", 0),
        ("corrupt_screen", 2),
    ],
)
def test_bad_input_gives_one_line_error_and_no_output(tmp_path, capsys, what, workers):
    root = make_agc_root(tmp_path, n_traj=2, n_frames=20)
    needle = _break(root, what)
    out = tmp_path / "ds"
    rc = main([str(root), "--game", GAME, "--output", str(out), "--workers", str(workers)])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.startswith("agc-to-lerobot: error: ") and needle in err, err
    assert "\n" not in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob(".ds.partial-*"))


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (
            ["--game", "pong"],
            "unknown game 'pong': the AGC games are mspacman, spaceinvaders, qbert, revenge, pinball",
        ),
        (["--game", "qbert"], "no trajectories for game 'qbert' (games here: mspacman)"),
        (["--trajectories", "1,4"], "4.txt: trajectory 4 not found"),
        (["--actions", "UP,JUMP"], "unknown action name(s) JUMP"),
        (["--stride", "7"], "pass --fps"),
        (["--min-score", "1e9"], "nothing to convert"),
    ],
)
def test_bad_arguments(tmp_path, capsys, extra, needle):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=20)
    args = [str(root), "--game", GAME, "--output", str(tmp_path / "ds"), "--workers", "0"]
    if extra[0] == "--game":
        args[2] = extra[1]
        extra = []
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err, err
    assert not (tmp_path / "ds").exists()


def test_output_inside_input_is_refused(tmp_path):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=20)
    with pytest.raises(agc_to_lerobot.AgcInputError, match="inside the AGC screens"):
        convert(root, GAME, root / "screens" / "ds", workers=0)
    with pytest.raises(agc_to_lerobot.AgcInputError, match="contain or replace"):
        convert(root, GAME, tmp_path, overwrite=True, workers=0)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupted_run_leaves_nothing(tmp_path, monkeypatch, exc):
    from dataset_tools import lerobot_episodes

    root = make_agc_root(tmp_path, n_traj=3, n_frames=20)
    real = lerobot_episodes.ImageEpisodeWriter.add_episode
    calls = []

    def add_then_fail(self, *a, **kw):
        calls.append(1)
        if len(calls) == 2:  # the first episode is already on disk in the temporary folder
            raise exc("interrupted")
        return real(self, *a, **kw)

    monkeypatch.setattr(lerobot_episodes.ImageEpisodeWriter, "add_episode", add_then_fail)
    out = tmp_path / "ds"
    with pytest.raises(exc):
        convert(root, GAME, out, workers=0)
    assert not out.exists() and not list(tmp_path.glob(".ds.partial-*"))

    # With --overwrite, a failed run keeps the previous dataset untouched.
    monkeypatch.setattr(lerobot_episodes.ImageEpisodeWriter, "add_episode", real)
    convert(root, GAME, out, workers=0)
    before = _tree_digest(out)
    calls.clear()
    monkeypatch.setattr(lerobot_episodes.ImageEpisodeWriter, "add_episode", add_then_fail)
    with pytest.raises(exc):
        convert(root, GAME, out, overwrite=True, stride=2, workers=0)
    assert _tree_digest(out) == before


def test_killed_run_leftovers_are_removed_next_time(tmp_path):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=20)
    stale = tmp_path / ".ds.partial-999999999-abc"  # a pid that cannot be running
    (stale / "ds" / "data").mkdir(parents=True)
    convert(root, GAME, tmp_path / "ds", workers=0)
    assert not stale.exists() and (tmp_path / "ds" / "meta" / "info.json").exists()


def test_video_storage(tmp_path):
    root = make_agc_root(tmp_path, n_traj=1, n_frames=24)
    s = convert(root, GAME, tmp_path / "ds", storage="video", workers=0)
    ds = _load(tmp_path / "ds", video_backend="pyav")
    assert ds.features["observation.image"]["dtype"] == "video" and s["storage"] == "video"
    _assert_round_trip(ds, root, exact=False)
    assert not (tmp_path / "ds" / "images").exists(), "staged frames are removed"
