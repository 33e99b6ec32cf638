"""Bad paths given to the small CLIs end in one line naming the path, not a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest
from checkpoint_fixture import FIXTURE

from lerobot_swinplus.jobs import hub, validation


def test_validation_names_a_missing_checkpoint_or_dataset(
    tmp_path: Path, mspacman_dataset: Path, capsys: pytest.CaptureFixture
) -> None:
    for argv, said in (
        (
            [str(tmp_path / "nope"), f"--dataset.root={mspacman_dataset}"],
            "nope is not a pretrained_model folder",
        ),
        ([str(FIXTURE), f"--dataset.root={tmp_path / 'nodata'}"], "nodata is not a LeRobot dataset"),
        ([str(FIXTURE), f"--dataset.root={mspacman_dataset}", "--eval-split=0"], "--eval-split must be in"),
    ):
        with pytest.raises(SystemExit) as e:
            validation.main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err


def test_push_of_a_missing_folder_is_one_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as e:
        hub.main([str(tmp_path / "nope"), "--repo-id", "user/model"])
    assert "is not a complete checkpoint: missing config.json" in str(e.value)
    assert "no model card" not in capsys.readouterr().out
