"""A checkpoint's saved `config.json`, found the way `PreTrainedConfig.from_pretrained` finds it: in a
local `pretrained_model/` folder, or on the hub by repo id (through the hub cache, so offline use
reads what was downloaded before)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from huggingface_hub import hf_hub_download
from huggingface_hub.constants import CONFIG_NAME

# `from_pretrained`'s arguments that choose which config.json a hub id means.
HUB_ARGUMENTS = ("revision", "cache_dir", "force_download", "proxies", "token", "local_files_only")


def saved_config_file(name_or_path: str | Path, hub_kwargs: Mapping[str, Any] | None = None) -> Path | None:
    """The `config.json` of a local folder or hub id; None where there is none (or the hub is out of
    reach), for the caller's own reader to report."""
    if Path(name_or_path).is_dir():
        path = Path(name_or_path) / CONFIG_NAME
        return path if path.is_file() else None
    hub_kwargs = hub_kwargs or {}
    try:
        return Path(
            hf_hub_download(
                repo_id=str(name_or_path),
                filename=CONFIG_NAME,
                **{k: hub_kwargs[k] for k in HUB_ARGUMENTS if k in hub_kwargs},
            )
        )
    except Exception:  # noqa: BLE001 - lerobot's own read raises the error the user should see
        return None


def read_saved_config(name_or_path: str | Path | None) -> dict[str, Any] | None:
    """The fields of a checkpoint's `config.json` (local folder or hub id), or None."""
    if not name_or_path:
        return None
    path = saved_config_file(name_or_path)
    return json.loads(path.read_text()) if path is not None else None
