"""Share an (evaluated) checkpoint folder on the hub, the way `lerobot-train` pushes one.

    swinplus-push runs/table4/swinplus/seed1/train/checkpoints/last/pretrained_model --repo-id USER/NAME

`lerobot-train --policy.push_to_hub=true --policy.repo_id=USER/NAME` pushes at the end of
training, before any evaluation, so its model card has no scores. `swinplus-table4` writes a card
with the measured figures into each checkpoint (`model_card.write_model_card`); this command then
uploads that folder with the same file patterns as lerobot (JSON, safetensors, the card), never a
pickle. `--policy.path=USER/NAME` then loads it with nothing but the installed plugin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

# lerobot's own upload patterns (PreTrainedPolicy.push_model_to_hub), minus YAML we never write.
ALLOW_PATTERNS = ["*.safetensors", "*.json", "*.md"]
REQUIRED = ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json")


def hub_files(folder: Path) -> list[str]:
    """The files of `folder` that an upload would include, checked for completeness."""
    from huggingface_hub.utils import filter_repo_objects

    folder = Path(folder)
    missing = [name for name in REQUIRED if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(f"{folder} is not a complete checkpoint: missing {', '.join(missing)}")
    names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    return list(filter_repo_objects(names, allow_patterns=ALLOW_PATTERNS))


def push_checkpoint(folder: Path, repo_id: str, private: bool | None = None) -> str:
    """Create `repo_id` (a model repo) if needed and upload the checkpoint folder; returns its URL."""
    from huggingface_hub import HfApi

    hub_files(folder)
    api = HfApi()
    repo_id = api.create_repo(repo_id=repo_id, private=private, exist_ok=True).repo_id
    info = api.upload_folder(
        repo_id=repo_id,
        repo_type="model",
        folder_path=str(folder),
        commit_message="Upload swinplus checkpoint and model card",
        allow_patterns=ALLOW_PATTERNS,
    )
    return info.repo_url.url


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint", type=Path, help="a pretrained_model folder")
    parser.add_argument("--repo-id", required=True, help="USER/NAME of the model repo")
    parser.add_argument("--private", action="store_true")
    args = parser.parse_args(argv)
    # The checkpoint is checked whole first: a missing folder is one error, not a note and then one.
    try:
        hub_files(args.checkpoint)
    except FileNotFoundError as e:
        raise SystemExit(f"swinplus-push: error: {e}") from None
    if not (args.checkpoint / "README.md").is_file():
        print(f"swinplus-push: note: {args.checkpoint} has no model card; write one with swinplus-table4")
    print(push_checkpoint(args.checkpoint, args.repo_id, args.private or None))


if __name__ == "__main__":
    main()
