"""Intercepts Hugging Face hub uploads in any Python process started with this folder on PYTHONPATH.

Nothing reaches the network: every upload call is recorded as one JSON line in
`$HUB_INTERCEPT_LOG`, and the files that would be uploaded (after the call's allow/ignore patterns)
are copied to `$HUB_INTERCEPT_DIR/<repo_type>/<repo_id>/`, which is then what the hub repo would hold.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

if os.environ.get("HUB_INTERCEPT_LOG"):
    import huggingface_hub
    import huggingface_hub.repocard
    from huggingface_hub import HfApi
    from huggingface_hub.utils import filter_repo_objects

    LOG = Path(os.environ["HUB_INTERCEPT_LOG"])
    STORE = Path(os.environ["HUB_INTERCEPT_DIR"])

    def _record(call: str, repo_id: str, repo_type: str | None, files: list[str], **extra) -> None:
        with LOG.open("a") as f:
            f.write(
                json.dumps(
                    {
                        "call": call,
                        "repo_id": repo_id,
                        "repo_type": repo_type or "model",
                        "files": sorted(files),
                        **extra,
                    }
                )
                + "\n"
            )

    def _dest(repo_id: str, repo_type: str | None) -> Path:
        return STORE / (repo_type or "model") / repo_id

    def create_repo(self, repo_id: str, *args, repo_type: str | None = None, **kwargs):
        _record("create_repo", repo_id, repo_type, [])
        return SimpleNamespace(repo_id=repo_id, url=f"intercepted://{repo_id}")

    def upload_folder(
        self,
        *,
        repo_id: str,
        folder_path,
        repo_type=None,
        allow_patterns=None,
        ignore_patterns=None,
        path_in_repo=None,
        **kwargs,
    ):
        root = Path(folder_path)
        rel = [p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()]
        files = list(filter_repo_objects(rel, allow_patterns=allow_patterns, ignore_patterns=ignore_patterns))
        for name in files:
            dst = _dest(repo_id, repo_type) / (path_in_repo or "") / name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / name, dst)
        _record("upload_folder", repo_id, repo_type, files)
        return SimpleNamespace(repo_url=SimpleNamespace(url=f"intercepted://{repo_id}"), oid="0" * 40)

    def upload_file(*args, path_or_fileobj, path_in_repo: str, repo_id: str, repo_type=None, **kwargs):
        dst = _dest(repo_id, repo_type) / path_in_repo
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path_or_fileobj, dst)
        _record("upload_file", repo_id, repo_type, [path_in_repo])
        return f"intercepted://{repo_id}/{path_in_repo}"

    def _noop(name: str):
        def call(self, repo_id: str, *args, repo_type: str | None = None, **kwargs):
            _record(name, repo_id, repo_type, [], **{k: str(v) for k, v in kwargs.items() if k == "tag"})

        return call

    HfApi.create_repo = create_repo
    HfApi.upload_folder = upload_folder
    HfApi.upload_file = lambda self, **kw: upload_file(**kw)
    for _name in ("create_tag", "delete_tag", "create_branch"):
        setattr(HfApi, _name, _noop(_name))
    huggingface_hub.repocard.upload_file = upload_file
    huggingface_hub.repocard.RepoCard.validate = lambda self, repo_type=None: None
