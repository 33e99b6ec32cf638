"""Sharing in the hub format: model cards, and uploads intercepted at the huggingface_hub calls.

The uploads run through the real entry points (`lerobot-train --policy.push_to_hub=true`,
`swinplus-push`, `agc-to-lerobot --push-to-hub`) with `tests/hub_intercept` on PYTHONPATH: its
sitecustomize replaces the upload calls by a recorder that copies what would be uploaded into a
folder standing in for the hub repo.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.policies.factory import make_pre_post_processors
from lerobot_fixtures import run_cli, train_command

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.model_card import make_model_card, write_model_card

BIN = Path(sys.executable).parent
INTERCEPT = Path(__file__).parent / "hub_intercept"
HUB_FORMAT = (".json", ".safetensors", ".md")


def run_intercepted(args: list[str], tmp_path: Path) -> tuple[list[dict], Path]:
    """Run a console script with hub uploads intercepted; returns the recorded calls and the store."""
    log, store = tmp_path / "hub_calls.jsonl", tmp_path / "hub"
    env = {
        "PYTHONPATH": os.pathsep.join([str(INTERCEPT), os.environ.get("PYTHONPATH", "")]),
        "HUB_INTERCEPT_LOG": str(log),
        "HUB_INTERCEPT_DIR": str(store),
    }
    run_cli(args, tmp_path, env)
    calls = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    return calls, store


def test_model_card_holds_the_figures() -> None:
    cfg = SwinPlusConfig(backbone="vit", action_names=["UP", "RIGHT", "LEFT", "DOWN"])
    figures = {"mean_score": 123.5, "best_score": 410.0, "heldout_accuracy": 0.4567, "episodes": 30}
    card = make_model_card(cfg, "user/mspacman", figures)
    assert card.data.library_name == "lerobot" and card.data.pipeline_tag == "robotics"
    assert {"lerobot", "swinplus", "vit", "atari"} <= set(card.data.tags)
    assert card.data.datasets == ["user/mspacman"]
    metrics = {r.metric_type: r.metric_value for r in card.data.eval_results}
    assert metrics == {"mean_reward": 123.5, "max_reward": 410.0, "accuracy": 0.4567}
    assert "| episodes | 30 |" in card.text and "--policy.backbone=vit" in card.text
    # Without figures there is no model-index, and the card says so.
    bare = make_model_card(cfg, "user/mspacman")
    assert bare.data.eval_results is None and "not evaluated yet" in bare.text
    # Its command plays the screens it was trained on: the env's default, or the pooling it records.
    assert "--env.max_pool_frames" not in card.text and "each screen the last of its frames" in card.text
    pooled = make_model_card(SwinPlusConfig(max_pool_frames=2, action_names=["UP"]), "user/mspacman")
    assert "--env.type=atari --env.max_pool_frames=2 " in pooled.text
    assert "the pixel-wise max of its last 2 frames" in pooled.text


@pytest.mark.slow
def test_train_push_then_share_an_evaluated_card(mspacman_dataset: Path, tmp_path: Path) -> None:
    """`lerobot-train --policy.push_to_hub=true` uploads exactly the hub-format files, and the
    uploaded folder alone plays through `lerobot-eval --policy.path`."""
    out = tmp_path / "run"
    flags = ("--policy.push_to_hub=true", "--policy.repo_id=user/swinplus-test")
    calls, store = run_intercepted(train_command(mspacman_dataset, out, *flags), tmp_path)
    uploads = [c for c in calls if c["call"] == "upload_folder"]
    assert {c["repo_id"] for c in uploads} == {"user/swinplus-test"}
    files = sorted(f for c in uploads for f in c["files"])
    assert files == sorted(
        [
            "README.md",
            "config.json",
            "model.safetensors",
            "train_config.json",
            "policy_preprocessor.json",
            "policy_preprocessor_step_3_normalizer_processor.safetensors",
            "policy_preprocessor_step_4_swinplus_preprocessor.safetensors",
            "policy_postprocessor.json",
            "policy_postprocessor_step_0_unnormalizer_processor.safetensors",
        ]
    )
    assert all(f.endswith(HUB_FORMAT) for f in files)  # no pickle, no .bin / .pt
    repo = store / "model" / "user" / "swinplus-test"
    card = (repo / "README.md").read_text()
    assert "library_name: lerobot" in card and "- swinplus" in card

    # The uploaded folder is the checkpoint: same weights, and it plays.
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    local, remote = SwinPlusPolicy.from_pretrained(ckpt), SwinPlusPolicy.from_pretrained(repo)
    for name, p in local.state_dict().items():
        assert torch.equal(p, remote.state_dict()[name]), name
    pre, _ = make_pre_post_processors(remote.config, pretrained_path=str(repo))
    assert torch.equal(
        pre.steps[-1].background,
        make_pre_post_processors(local.config, pretrained_path=str(ckpt))[0].steps[-1].background,
    )
    run_cli(
        [
            "lerobot-eval",
            f"--policy.path={repo}",
            "--env.type=atari",
            "--env.max_episode_steps=20",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            "--policy.device=cpu",
            f"--output_dir={tmp_path / 'eval'}",
        ],
        tmp_path,
    )

    # After evaluation: write the figures into the card and share with swinplus-push.
    write_model_card(ckpt, "user/mspacman", {"mean_score": 70.0, "best_score": 90.0, "episodes": 2})
    calls, store = run_intercepted(["swinplus-push", str(ckpt), "--repo-id", "user/swinplus-eval"], tmp_path)
    pushed = [c for c in calls if c["call"] == "upload_folder" and c["repo_id"] == "user/swinplus-eval"]
    assert len(pushed) == 1
    expected = sorted(p.name for p in ckpt.iterdir() if p.name.endswith(HUB_FORMAT))
    assert pushed[0]["files"] == expected and "README.md" in expected
    card = (store / "model" / "user" / "swinplus-eval" / "README.md").read_text()
    assert "value: 70.0" in card and "mean_reward" in card


def test_swinplus_push_refuses_an_incomplete_folder(tmp_path: Path) -> None:
    (tmp_path / "config.json").write_text("{}")
    proc = subprocess.run(
        [str(BIN / "swinplus-push"), str(tmp_path), "--repo-id", "user/x"], capture_output=True, text=True
    )
    assert proc.returncode != 0 and "missing model.safetensors" in proc.stderr


def test_agc_to_lerobot_push_to_hub(tmp_path: Path) -> None:
    from agc_fixtures import make_agc_root

    root = make_agc_root(tmp_path / "agc", n_traj=2, n_frames=20)
    out = tmp_path / "ds"
    calls, store = run_intercepted(
        [
            "agc-to-lerobot",
            str(root),
            "--game",
            "mspacman",
            "--output",
            str(out),
            "--repo-id",
            "user/agc-mspacman",
            "--push-to-hub",
            "--workers",
            "0",
        ],
        tmp_path,
    )
    uploads = [c for c in calls if c["call"] == "upload_folder"]
    assert len(uploads) == 1 and uploads[0]["repo_type"] == "dataset"
    local = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert uploads[0]["files"] == local  # the whole dataset folder: data/ and meta/
    assert any(c["call"] == "upload_file" and c["files"] == ["README.md"] for c in calls)  # dataset card
    assert any(c["call"] == "create_tag" for c in calls)  # the codebase version tag lerobot adds
    # What the hub repo would hold loads as a LeRobot dataset.
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("user/agc-mspacman", root=store / "dataset" / "user" / "agc-mspacman")
    assert len(ds) == len(LeRobotDataset("user/agc-mspacman", root=out))


def test_agc_to_lerobot_push_needs_a_hub_repo_id(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            str(BIN / "agc-to-lerobot"),
            str(tmp_path),
            "--game",
            "mspacman",
            "--output",
            str(tmp_path / "o"),
            "--push-to-hub",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--push-to-hub needs --repo-id" in proc.stderr
