"""AGC reading: trajectory dialects, errors naming file and line, screens, repairs, action set, planning."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import PIL.Image
import pytest
from agc_fixtures import format_rows_spaced, frame_pool, tall_screen
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dataset_tools.agc_actions import DROPPED, ActionSet
from dataset_tools.agc_episode import plan_episode
from dataset_tools.agc_errors import AgcFormatError, AgcInputError
from dataset_tools.agc_layout import ALE_ACTION_IDS, ALE_ACTION_NAMES, AgcRow, format_rows
from dataset_tools.agc_parser import (
    ABSURD_SCORE,
    count_screens,
    parse_trajectory_text,
    read_trajectory,
    repair_trajectory,
)
from dataset_tools.agc_screens import is_rgb8_png, load_screen, read_screen

P = Path("/data/trajectories/mspacman/7.txt")


def _rows(n: int, action: int = 2) -> list[AgcRow]:
    return [AgcRow(k, 10 * (k % 3 == 1), 10 * ((k + 1) // 3), k == n - 1, action) for k in range(n)]


def _parse(text: str):
    return parse_trajectory_text(text, P, 7)


# --- dialects -------------------------------------------------------------------------------------


def test_v1_and_v2_texts_parse_to_the_same_rows():
    rows = _rows(12, action=5)
    v2 = _parse(format_rows(7, rows, "v2"))
    v1 = _parse(format_rows(7, rows, "v1"))
    v1_spaced = _parse(format_rows_spaced(7, rows, "v1"))
    assert (v2.dialect, v1.dialect, v1_spaced.dialect) == ("v2", "v1", "v1")
    for t in (v2, v1, v1_spaced):
        assert t.rows() == rows
        assert t.meta_id == 7 and t.traj_id == 7
        assert t.lineno.tolist() == list(range(3, 15))
    assert v1.terminal.dtype == bool and v1.terminal.tolist() == [False] * 11 + [True]


row_strategy = st.tuples(
    st.integers(-5000, 5000),
    st.integers(0, 2_000_000),
    st.booleans(),
    st.integers(0, len(ALE_ACTION_NAMES) - 1),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    fields=st.lists(row_strategy, min_size=1, max_size=40),
    dialect=st.sampled_from(["v1", "v2"]),
    spaces=st.booleans(),
    crlf=st.booleans(),
    trailing_blank=st.booleans(),
    meta_id=st.integers(0, 10**6),
)
def test_parser_round_trips_generated_rows(fields, dialect, spaces, crlf, trailing_blank, meta_id):
    """Any rows written in either dialect (spaces, CRLF, trailing blank lines) parse back exactly."""
    rows = [AgcRow(k, r, s, t, a) for k, (r, s, t, a) in enumerate(fields)]
    text = format_rows_spaced(meta_id, rows, dialect) if spaces else format_rows(meta_id, rows, dialect)
    if trailing_blank:
        text += "\n  \n"
    if crlf:
        text = text.replace("\n", "\r\n")
    traj = _parse(text)
    assert traj.rows() == rows
    assert traj.meta_id == meta_id
    assert traj.dialect == dialect
    assert len(traj) == len(rows)
    assert traj.lineno.tolist() == list(range(3, 3 + len(rows)))


# --- errors name the file and line ------------------------------------------------------------


GOOD = format_rows(7, _rows(5), "v2").splitlines()


def _with_line(i: int, text: str | None) -> str:
    lines = list(GOOD)
    if text is None:
        del lines[i]
    else:
        lines[i] = text
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("", 1, "empty trajectory"),
        (_with_line(0, "trajectory 7"), 1, "db traj id"),
        (_with_line(1, "frame,reward,score,action"), 2, "header"),
        ("db traj id : 7\n", 2, "missing header"),
        ("db traj id : 7\nframe,reward,score,terminal,action\n", 3, "no rows"),
        (_with_line(4, "2,0,0,0"), 5, "4 fields"),
        (_with_line(4, "2,ten,0,0,2"), 5, "reward is not an integer"),
        (_with_line(4, "2,0,0,maybe,2"), 5, "terminal 'maybe'"),
        (_with_line(4, "2,0,0,0,18"), 5, "unknown action id 18"),
        (_with_line(4, "2,0,0,0,-1"), 5, "unknown action id -1"),
        (_with_line(4, None), 5, "missing row(s) 2..2"),
        (_with_line(4, "1,0,0,0,2"), 5, "repeated or out-of-order"),
    ],
)
def test_malformed_trajectories_name_file_and_line(text, line, needle):
    with pytest.raises(AgcFormatError) as e:
        _parse(text)
    msg = str(e.value)
    assert msg.startswith(f"{P}:{line}: "), msg
    assert needle in msg
    assert "\n" not in msg


def test_read_trajectory_errors(tmp_path):
    bad_name = tmp_path / "seven.txt"
    bad_name.write_text("\n".join(GOOD))
    with pytest.raises(AgcFormatError, match="file name"):
        read_trajectory(bad_name)
    binary = tmp_path / "3.txt"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(AgcFormatError, match=r"3\.txt: not a text file"):
        read_trajectory(binary)
    with pytest.raises(AgcFormatError, match="cannot read"):
        read_trajectory(tmp_path / "4.txt")


# --- screens ----------------------------------------------------------------------------------------


def test_count_screens(tmp_path):
    d = tmp_path / "screens" / "mspacman" / "1"
    with pytest.raises(AgcFormatError, match="screens folder is missing"):
        count_screens(d)
    d.mkdir(parents=True)
    assert count_screens(d) == 0
    for k in (0, 1, 2, 3):
        (d / f"{k}.png").write_bytes(b"x")
    (d / ".DS_Store").write_bytes(b"x")
    (d / "notes.txt").write_bytes(b"x")
    assert count_screens(d) == 4
    (d / "1.png").unlink()
    with pytest.raises(AgcFormatError) as e:
        count_screens(d)
    assert str(e.value).startswith(f"{d / '1.png'}: screen missing (frame 1)")


def _write_png(path: Path, rgb: np.ndarray) -> Path:
    cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1]))
    return path


def test_screens_are_read_bit_exact_and_v1_captures_repaired(tmp_path):
    frames, _, _ = frame_pool(4)
    f = frames[3]
    png = _write_png(tmp_path / "0.png", f)
    bgr, original, resized = load_screen(png, 0)
    assert original == png.read_bytes() and is_rgb8_png(original) and not resized
    assert np.array_equal(read_screen(png), f)
    assert np.array_equal(bgr[..., ::-1], f)
    tall = _write_png(tmp_path / "1.png", tall_screen(f))
    assert cv2.imread(str(tall)).shape == (213, 160, 3)
    _, original, resized = load_screen(tall, 1)
    assert resized and original is None
    assert np.array_equal(read_screen(tall), f)


def test_other_png_kinds_are_converted_not_passed_through(tmp_path):
    frames, _, _ = frame_pool(4)
    f = frames[2]
    rgba = np.concatenate([f, np.full((210, 160, 1), 255, np.uint8)], axis=2)
    PIL.Image.fromarray(rgba).save(tmp_path / "rgba.png")
    PIL.Image.fromarray(f).convert("P").save(tmp_path / "pal.png")
    PIL.Image.fromarray(f[..., 0]).save(tmp_path / "grey.png")
    for name in ("rgba", "pal", "grey"):
        rgb_again, original, _ = load_screen(tmp_path / f"{name}.png", 0)
        assert original is None, name
        assert rgb_again.shape == (210, 160, 3)
    assert np.array_equal(read_screen(tmp_path / "rgba.png"), f)
    assert np.array_equal(read_screen(tmp_path / "grey.png"), np.repeat(f[..., :1], 3, axis=2))


def test_bad_screens_name_file_and_frame(tmp_path):
    frames, _, _ = frame_pool(4)
    good = _write_png(tmp_path / "0.png", frames[0]).read_bytes()
    (tmp_path / "5.png").write_bytes(good[: len(good) // 2])
    (tmp_path / "6.png").write_bytes(b"")
    _write_png(tmp_path / "7.png", frames[0][:200])
    for k, needle in ((5, "not a readable image"), (6, "not a readable image"), (7, "is 200x160")):
        with pytest.raises(AgcFormatError) as e:
            load_screen(tmp_path / f"{k}.png", k)
        assert str(e.value).startswith(f"{tmp_path / f'{k}.png'}: screen of frame {k}")
        assert needle in str(e.value)


# --- repairs ----------------------------------------------------------------------------------------


def test_repairs_and_strict():
    rows = _rows(10)
    rows[1] = AgcRow(1, -270, 0, False, 2)
    rows[5] = AgcRow(5, 10, 1_650_000, False, 2)
    rows[6] = AgcRow(6, -1_649_990, 20, False, 2)  # the score coming back down
    traj = _parse(format_rows(7, rows))
    fixed, rep = repair_trajectory(traj, n_screens=8)
    assert len(fixed) == 8 and rep.rows_without_screen == 2 and rep.screens_without_row == 0
    assert rep.negative_rewards == 2 and rep.absurd_scores == 1
    assert fixed.reward[[1, 5, 6]].tolist() == [0, 0, 0]
    assert fixed.reward[[2, 3, 4]].tolist() == traj.reward[[2, 3, 4]].tolist()
    assert traj.reward[1] == -270, "the input trajectory is not modified"
    assert len(rep.notes) == 3
    _, rep = repair_trajectory(traj, n_screens=12)
    assert rep.screens_without_row == 2
    with pytest.raises(AgcFormatError, match=r"7\.txt:11: 10 rows but only 8 screens"):
        repair_trajectory(traj, 8, strict=True)
    with pytest.raises(AgcFormatError, match=r"7\.txt:4: negative reward"):
        repair_trajectory(traj, 10, strict=True)
    with pytest.raises(AgcFormatError, match="but no screens"):
        repair_trajectory(traj, 0)
    assert ABSURD_SCORE <= 1_650_000


# --- action set and episode planning ------------------------------------------------------------


def test_action_set_rule():
    paper = ActionSet(["UP", "RIGHT", "LEFT", "DOWN"])
    ids = ALE_ACTION_IDS
    assert paper.map(np.array([ids["UP"], ids["DOWN"], ids["UPFIRE"], ids["LEFTFIRE"]])).tolist() == [
        0,
        3,
        0,
        2,
    ]
    for name in ("NOOP", "FIRE", "UPLEFT", "DOWNRIGHTFIRE"):
        assert paper.table[ids[name]] == DROPPED, name
    assert paper.mapped[ids["UPFIRE"]] and not paper.mapped[ids["UP"]]
    assert paper.rules[ids["UP"]] == "kept" and paper.rules[ids["NOOP"]] == "dropped"
    with_noop = ActionSet(["noop", "up", "upfire"])
    assert with_noop.table[ids["FIRE"]] == 0, "FIRE folds onto NOOP when NOOP is kept"
    assert with_noop.table[ids["UPFIRE"]] == 2, "a FIRE variant in the set keeps its own class"
    with pytest.raises(AgcInputError, match="unknown action name"):
        ActionSet(["UP", "JUMP"])
    with pytest.raises(AgcInputError, match="repeats"):
        ActionSet(["UP", "UP"])
    with pytest.raises(AgcInputError, match="empty"):
        ActionSet([])


def _oracle(rows: list[AgcRow], stride: int, table: np.ndarray):
    """Row-by-row reference for `plan_episode` (docs/dataset.md, next.reward / next.done): row k's
    reward and terminal belong to the last kept row before k (to the first kept row for the rows up
    to it), and the last kept row ends the episode."""
    n = len(rows)
    kept = [j for j in range(0, n, stride) if table[rows[j].action] != DROPPED]
    owner = [max((j for j in kept if j < k), default=kept[0]) if kept else None for k in range(n)]
    out = []
    for i, j in enumerate(kept):
        owned = [rows[k] for k in range(n) if owner[k] == j]
        done = i == len(kept) - 1 or any(r.terminal for r in owned)
        out.append((j, int(table[rows[j].action]), float(sum(r.reward for r in owned)), done))
    return out


@settings(max_examples=60, deadline=None)
@given(
    fields=st.lists(
        st.tuples(st.integers(0, 50), st.booleans(), st.integers(0, 17)), min_size=1, max_size=50
    ),
    stride=st.integers(1, 6),
)
def test_plan_episode_matches_row_by_row_reference(fields, stride):
    rows = [AgcRow(k, r, 0, t, a) for k, (r, t, a) in enumerate(fields)]
    traj = _parse(format_rows(1, rows))
    acts = ActionSet(["UP", "RIGHT", "LEFT", "DOWN"])
    plan = plan_episode(traj, acts, stride)
    got = list(
        zip(plan.rows.tolist(), plan.action.tolist(), plan.reward.tolist(), plan.done.tolist(), strict=True)
    )
    assert got == _oracle(rows, stride, acts.table)
    assert plan.agc_action.tolist() == [rows[j].action for j in plan.rows]
    assert plan.dropped_stride + len(plan) + plan.dropped_actions.sum() == len(rows)
    assert plan.score == sum(r.reward for r in rows)
    assert plan.presses.sum() == len(range(0, len(rows), stride))
    if len(plan):
        assert plan.reward.sum() == plan.score, "the episode's rewards sum to its score"
        assert plan.done[-1], "the last frame ends the episode"
