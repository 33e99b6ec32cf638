"""Bad input to the main job fails before any work: one line naming the flag and value, a non-zero
exit status, nothing written at the output."""

from __future__ import annotations

from pathlib import Path

import pytest
from agc_fixtures import make_agc_root

from lerobot_swinplus.jobs.pipeline.cli import main


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--episodes", "0"], "--episodes must be >= 1, got 0"),
        (["--steps", "0"], "--steps must be >= 1, got 0"),
        (["--epochs", "-1"], "--epochs must be > 0, got -1.0"),
        (["--eval-episodes", "0"], "--eval-episodes must be >= 1, got 0"),
        (["--dagger-rounds", "-2"], "--dagger-rounds must be >= 0, got -2"),
        (["--train-processes", "0"], "--train-processes must be >= 1, got 0"),
        (["--noise", "1.5"], "--noise must be in [0, 1], got 1.5"),
        (["--candidates", "0"], "--candidates must be >= 1, got 0"),
        (["--select-episodes", "0"], "--select-episodes must be >= 1, got 0"),
        (["--candidates", "2", "--train-processes", "2"], "exclude `train_processes` > 1, got 2"),
        (["--max-pool-frames", "0"], "--max-pool-frames must be in [1, frameskip=4], got 0"),
        (["--max-pool-frames", "5"], "--max-pool-frames must be in [1, frameskip=4], got 5"),
        (["--resume", "--overwrite"], "--resume and --overwrite exclude each other"),
        (["--resume"], "nothing to resume"),
    ],
)
def test_impossible_flags(tmp_path: Path, flags: list[str], needle: str, capsys) -> None:
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        main(["--output", str(out), *flags])
    assert e.value.code != 0 and needle in str(e.value.code)
    assert "\n" not in str(e.value.code)  # one line
    assert not out.exists()


def test_unknown_scale_is_refused_by_the_parser(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        main(["--output", str(out), "--scale", "huge"])
    assert e.value.code == 2 and "--scale" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("flags", [["--keep-frozen"], ["--noop-max", "0"], ["--dagger-expert-episodes", "8"]])
def test_retired_flags_are_refused_by_the_parser(tmp_path: Path, flags: list[str], capsys) -> None:
    """The levers measured and not adopted (kept at the git tag `retired-levers`) are gone."""
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        main(["--output", str(out), *flags])
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"unrecognized arguments: {' '.join(flags)}" in err and not out.exists()


def test_agc_root_that_is_not_an_agc_release(tmp_path: Path) -> None:
    (tmp_path / "photos").mkdir()
    for root, needle in ((tmp_path / "photos", "not an AGC release"), (tmp_path / "absent", "not a folder")):
        with pytest.raises(SystemExit) as e:
            main(["--output", str(tmp_path / "run"), "--agc-root", str(root)])
        assert f"--agc-root {root}" in str(e.value.code) and needle in str(e.value.code)
    one = make_agc_root(tmp_path, n_traj=1, n_frames=4)
    with pytest.raises(SystemExit) as e:
        main(["--output", str(tmp_path / "run"), "--agc-root", str(one)])
    assert "need >= 2 (one is held out)" in str(e.value.code)
    two = make_agc_root(tmp_path / "two", n_traj=2, n_frames=4)
    with pytest.raises(SystemExit) as e:
        main(["--output", str(tmp_path / "run"), "--agc-root", str(two), "--max-pool-frames", "2"])
    assert "--max-pool-frames 2: an AGC release's screens are single frames" in str(e.value.code)
    assert not (tmp_path / "run").exists()


def test_max_pool_frames_overrides_the_scale(tmp_path: Path) -> None:
    """`--max-pool-frames` replaces the scale's pooling in the recipe, and so in every recording and
    game of the job (`Job.max_pool_frames`); without it the scale's stays."""
    from lerobot_swinplus.jobs.pipeline.cli import parse_args, recipe_from
    from lerobot_swinplus.jobs.recipes import SCALES
    from lerobot_swinplus.jobs.run_folder import Job

    for scale in ("default", "long"):
        kept = parse_args(["--scale", scale])
        assert recipe_from(kept).max_pool_frames == SCALES[scale].max_pool_frames
        for pool in (1, 3):
            args = parse_args(["--scale", scale, "--max-pool-frames", str(pool)])
            assert Job(tmp_path, recipe_from(args), args).max_pool_frames == pool


def test_output_that_cannot_be_written(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for out, needle in ((blocker, "is a file, not a folder"), (blocker / "run", "cannot be written")):
        with pytest.raises(SystemExit) as e:
            main(["--output", str(out)])
        assert f"--output {out}" in str(e.value.code) and needle in str(e.value.code)
    assert blocker.read_text() == "x"


def test_a_non_empty_output_is_kept(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(SystemExit) as e:
        main(["--output", str(out), "--steps", "5"])
    assert "--overwrite" in str(e.value.code) and "--resume" in str(e.value.code)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_a_policy_trained_on_an_agc_release_plays_single_frames(tmp_path: Path) -> None:
    """An AGC release stores single console frames, so its policy's games (lerobot-eval) and recordings
    (agc-record's on-policy and DAgger games) turn the env's screen pooling off; recorded data keeps
    the default, which the env shares."""
    from lerobot_swinplus.game.atari_env import DEFAULT_MAX_POOL_FRAMES, AtariEnv
    from lerobot_swinplus.game.configuration_atari import AtariEnvConfig
    from lerobot_swinplus.game.recorder import RecordSettings
    from lerobot_swinplus.jobs.commands import eval_command, screen_pool

    assert screen_pool(tmp_path) == 1 and screen_pool(None) is None
    assert screen_pool(tmp_path, recorded=2) == 1 and screen_pool(None, recorded=2) == 2
    release = eval_command(
        tmp_path / "ckpt", tmp_path / "eval", 30, 1000, max_pool_frames=screen_pool(tmp_path)
    )
    recorded = eval_command(tmp_path / "ckpt", tmp_path / "eval", 30, 1000, max_pool_frames=screen_pool(None))
    assert "--env.max_pool_frames=1" in release
    assert not any(a.startswith("--env.max_pool_frames") for a in recorded)
    defaults = (
        AtariEnvConfig().max_pool_frames,
        RecordSettings().max_pool_frames,
        AtariEnv().max_pool_frames,
    )
    assert defaults == (DEFAULT_MAX_POOL_FRAMES,) * 3
