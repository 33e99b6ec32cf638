"""The expert's press values (issue 56): written beside a recording, carried into the dataset frame by
frame, read through the screen cache as lerobot reads them, and learnt from through `distill_mix`."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from lerobot.datasets import LeRobotDataset
from lerobot_fixtures import make_config, run_cli, train_command

from dataset_tools.agc_errors import AgcFormatError
from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS, read_frozen, trajectory_path
from dataset_tools.agc_parser import read_trajectory
from dataset_tools.agc_to_lerobot import convert
from dataset_tools.agc_values import VALUES_FEATURE, read_values, values_path, write_values
from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.data import cached_items
from lerobot_swinplus.game.expert.planner import HEADING_BONUS, TIE_NOISE
from lerobot_swinplus.game.recorder import record
from lerobot_swinplus.policy import distillation

GAME = "mspacman"
STEPS = 120
CLASS_OF = {ALE_ACTION_IDS[n]: k for k, n in enumerate(PAPER_ACTIONS)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short noisy episodes: the noise's presses leave the expert's path, its values label them."""
    root = tmp_path_factory.mktemp("valued")
    record(GAME, 2, root, seed=3, max_steps=STEPS, noise=0.2, progress=False)
    return root


@pytest.fixture(scope="module")
def dataset(recorded: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("valued_data") / "data"
    convert(recorded, GAME, out, fps=15, workers=0, repo_id="local/mspacman")
    return out


def test_the_recorder_values_every_labelled_decision(recorded: Path) -> None:
    """One row per decision that is not frozen, every press valued (none left at -inf), and the label
    the best of them up to the heading bonus and the tie noise."""
    traj = read_trajectory(trajectory_path(recorded, GAME, 0))
    names, values = read_values(recorded, GAME, 0, len(traj))
    assert names == PAPER_ACTIONS
    frozen = read_frozen(recorded, GAME, 0)
    valued = ~np.isnan(values).any(axis=1)
    np.testing.assert_array_equal(valued[:STEPS], ~frozen)
    assert not valued[STEPS], "the final state is no decision"
    assert valued.sum() > 30
    for k in np.flatnonzero(valued):
        label = CLASS_OF[int(traj.action[k])]
        assert values[k, label] >= values[k].max() - HEADING_BONUS - TIE_NOISE - 1e-3, f"row {k}"


def test_the_dataset_carries_the_values_frame_by_frame(recorded: Path, dataset: Path) -> None:
    ds = LeRobotDataset("local/mspacman", root=dataset)
    assert ds.meta.features[VALUES_FEATURE]["names"] == list(PAPER_ACTIONS)
    n_rows = {t: len(read_trajectory(trajectory_path(recorded, GAME, t))) for t in (0, 1)}
    source = {t: read_values(recorded, GAME, t, n)[1] for t, n in n_rows.items()}
    for i in range(ds.num_frames):
        item = ds[i]
        episode, frame = int(item["episode_index"]), int(item["agc_frame"])
        np.testing.assert_allclose(item[VALUES_FEATURE].numpy(), source[episode][frame], err_msg=f"frame {i}")


def test_the_screen_cache_serves_the_values_as_lerobot(dataset: Path, tmp_path: Path, monkeypatch) -> None:
    root = tmp_path / "copy"
    shutil.copytree(dataset, root)
    delta = {"observation.image": [-1 / 15, 0.0]}
    old = LeRobotDataset("local/mspacman", root=root, delta_timestamps=delta)
    old_items = [old[i] for i in range(old.num_frames)]
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")
    new = LeRobotDataset("local/mspacman", root=root, delta_timestamps=delta)
    reader = new._ensure_reader()
    assert reader._swinplus_screens is not None and cached_items._rows_of(reader) is not None
    for i, want in enumerate(old_items):
        got = new[i]
        assert list(got) == list(want)
        for key, value in want.items():
            if isinstance(value, torch.Tensor):
                assert got[key].dtype == value.dtype and torch.equal(got[key], value), (i, key)


def test_a_recording_without_values_converts_as_a_release(recorded: Path, tmp_path: Path) -> None:
    """No values file: no feature. Values for one trajectory of two: none kept, and the summary says
    why."""
    root = tmp_path / "agc"
    shutil.copytree(recorded, root)
    values_path(root, GAME, 1).unlink()
    summary = convert(root, GAME, tmp_path / "some", fps=15, workers=0)
    assert summary["values"] is None and any(VALUES_FEATURE in w for w in summary["warnings"])
    assert VALUES_FEATURE not in LeRobotDataset("x", root=tmp_path / "some").meta.features
    values_path(root, GAME, 0).unlink()
    summary = convert(root, GAME, tmp_path / "none", fps=15, workers=0)
    assert summary["values"] is None and not summary["warnings"]


def test_bad_values_files_name_the_line(recorded: Path, tmp_path: Path) -> None:
    root = tmp_path / "agc"
    shutil.copytree(recorded, root)
    n = len(read_trajectory(trajectory_path(root, GAME, 0)))
    path = values_path(root, GAME, 0)
    lines = path.read_text().splitlines()
    for bad, where in (
        (lines[:2] + ["61,1,2,3"], 3),
        (lines[:2] + [lines[1]], 3),
        (lines[:1] + ["x,1,2,3,4"], 2),
    ):
        path.write_text("\n".join(bad) + "\n")
        with pytest.raises(AgcFormatError) as err:
            read_values(root, GAME, 0, n)
        assert err.value.line == where and str(path) in str(err.value)
    # A kept frame without values is refused by the converter, naming the file.
    write_values(root, GAME, 0, PAPER_ACTIONS, [])
    with pytest.raises(AgcFormatError, match="no values for frame"):
        convert(root, GAME, tmp_path / "out", fps=15, workers=0)


def test_equal_values_get_equal_mass() -> None:
    values = torch.tensor([[9.8, 9.8, -10_000.0, 3.0], [1.0, 1.0, 1.0, 1.0]])
    target = distillation.value_targets(values, temperature=10.0)
    assert torch.allclose(target.sum(-1), torch.ones(2))
    assert target[0, 0] == target[0, 1] and target[0, 2] == 0 and target[0, 3] < target[0, 0]
    assert torch.equal(target[1], torch.full((4,), 0.25))


def _batch(n: int = 4) -> dict[str, torch.Tensor]:
    torch.manual_seed(1)
    return {
        "observation.image": torch.randn(n, 3, 252, 234),
        "action": torch.tensor([0, 1, 2, 3][:n]),
        VALUES_FEATURE: torch.tensor([[5.0, 5.0, -9_000.0, 1.0]] * n),
    }


def test_the_loss_is_the_cross_entropy_at_mix_0_and_the_kl_at_mix_1() -> None:
    batch = _batch()
    losses = {}
    for mix in (0.0, 1.0):
        torch.manual_seed(0)
        policy = SwinPlusPolicy(make_config(distill_mix=mix, distill_temperature=2.0)).eval()
        losses[mix] = policy.forward(batch)[0]
    logits = policy.head_logits(batch)
    weights = policy.config.head_weights
    ce = sum(w * F.cross_entropy(lg, batch["action"]) for w, lg in zip(weights, logits, strict=True))
    soft = torch.softmax(batch[VALUES_FEATURE] / 2.0, -1)
    kl = sum(
        w * (soft * (soft.clamp_min(1e-30).log() - F.log_softmax(lg, -1))).sum(-1).mean()
        for w, lg in zip(weights, logits, strict=True)
    )
    assert torch.allclose(losses[0.0], ce, atol=1e-5)
    assert torch.allclose(losses[1.0], kl, atol=1e-5)


def test_a_mix_without_values_is_refused() -> None:
    batch = _batch()
    del batch[VALUES_FEATURE]
    policy = SwinPlusPolicy(make_config(distill_mix=0.5))
    with pytest.raises(ValueError, match=VALUES_FEATURE):
        policy.forward(batch)
    SwinPlusPolicy(make_config()).forward(batch)  # mix 0 needs no values


@pytest.mark.parametrize(("field", "value"), [("distill_mix", 1.5), ("distill_temperature", 0.0)])
def test_distill_fields_are_validated(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        make_config(**{field: value})


def test_lerobot_train_distils_the_values(dataset: Path, tmp_path: Path) -> None:
    """Through the standard lerobot-train: the preprocessor hands the values to the loss (a dropped key
    would end the run with the error above)."""
    out = tmp_path / "train"
    flags = ["--policy.distill_mix=0.5", "--policy.background_frames=8", "--policy.push_to_hub=false"]
    run_cli(train_command(dataset, out, *flags, save_freq=None), cwd=tmp_path)
    assert (out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    assert distillation.VALUES_KEY == VALUES_FEATURE
