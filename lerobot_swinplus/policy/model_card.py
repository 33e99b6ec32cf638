"""Model cards for swinplus checkpoints (the README.md of a hub-format folder).

The card's YAML header carries the metadata LeRobot and the hub index: `library_name: lerobot`,
`pipeline_tag: robotics`, tags (lerobot, swinplus, the backbone, atari, imitation-learning), the
training dataset, and, once a checkpoint has been evaluated, a `model-index` with the measured
figures (game score, held-out accuracy) so the hub shows them as evaluation results.

`lerobot-train --policy.push_to_hub=true` writes a card without figures (it pushes before any
evaluation); `write_model_card` rewrites it with the figures, and `lerobot_swinplus.hub` pushes
the evaluated folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from huggingface_hub import EvalResult, ModelCard, ModelCardData

from .configuration_swinplus import SwinPlusConfig

PAPER = (
    "Park & Sung 2023, Imitation Learning through Image Augmentation Using Enhanced Swin Transformer Model"
)
BACKBONE_TEXT = {
    "swinplus": "the paper's Swin Transformer+ (conv patch encoder, padding mask, plain / shift / "
    "shift+reverse blocks whose shifted features act as augmentation)",
    "swin": "a standard Swin Transformer (linear patch embedding, W-MSA / SW-MSA with reverse, no padding mask)",
    "vit": "a Vision Transformer over the same patches",
    "dt": "a Decision Transformer over a short context of frames, returns-to-go and previous actions",
}

# figures key -> (metric type, human name) in the model-index.
METRICS = {
    "mean_score": ("mean_reward", "mean game score"),
    "best_score": ("max_reward", "best game score"),
    "heldout_accuracy": ("accuracy", "held-out action accuracy"),
}


def make_model_card(
    config: SwinPlusConfig,
    dataset_repo_id: str,
    figures: dict[str, Any] | None = None,
    env_name: str = "ALE/MsPacman-v5",
    license: str | None = None,
) -> ModelCard:
    """A model card. `figures` may hold `mean_score`, `best_score`, `score_std`,
    `episodes`, `heldout_accuracy`, `steps`, `seed` and `protocol` (free text)."""
    figures = dict(figures or {})
    name = "swinplus" if config.backbone == "swinplus" else f"swinplus-{config.backbone}"
    evals = [
        EvalResult(
            task_type="reinforcement-learning",
            task_name="Imitation learning",
            dataset_type=env_name,
            dataset_name=env_name,
            metric_type=metric,
            metric_name=label,
            metric_value=float(figures[key]),
        )
        for key, (metric, label) in METRICS.items()
        if figures.get(key) is not None
    ]
    data = ModelCardData(
        license=license or config.license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted({"lerobot", "robotics", "swinplus", config.backbone, "atari", "imitation-learning"}),
        datasets=[dataset_repo_id],
        model_name=name,
        eval_results=evals or None,
    )
    rows = "\n".join(f"| {k} | {v} |" for k, v in figures.items()) or "| (not evaluated yet) | |"
    pool = config.max_pool_frames
    # The env must show the screens the policy was trained on; 1 is the atari env's default.
    pool_flag = "" if pool == 1 else f" --env.max_pool_frames={pool}"
    screens = "the last of its frames" if pool == 1 else f"the pixel-wise max of its last {pool} frames"
    text = f"""---
{data.to_yaml()}
---

# {name}

A LeRobot policy (`--policy.type=swinplus --policy.backbone={config.backbone}`) for Atari from
images: the paper's Preprocessor (background removal, resize, normalisation), {BACKBONE_TEXT[config.backbone]},
and the Action model (one head per block, weighted cross-entropy). Paper: {PAPER}.

Trained on `{dataset_repo_id}`, each screen {screens}; actions: {", ".join(config.action_names)}.

## Evaluation (measured, {env_name})

| figure | value |
|---|---|
{rows}

## Use

```bash
pip install lerobot_policy_swinplus
lerobot-eval --policy.path=<this folder or repo> --env.type=atari{pool_flag} --eval.n_episodes=30 --eval.batch_size=1
```

The folder holds only JSON, safetensors and this card: `config.json`, `model.safetensors`, the
processor pipelines and the Preprocessor's background (`*swinplus_preprocessor.safetensors`).
"""
    # ModelCard parses the YAML header back (a malformed one raises); `validate()` would need the hub.
    return ModelCard(text)


def write_model_card(
    checkpoint: Path, dataset_repo_id: str, figures: dict[str, Any] | None = None, **kwargs: Any
) -> Path:
    """Write `checkpoint/README.md` for the checkpoint's own config; returns its path."""
    config = SwinPlusConfig.from_pretrained(checkpoint)
    path = Path(checkpoint) / "README.md"
    make_model_card(config, dataset_repo_id, figures, **kwargs).save(str(path))
    return path
