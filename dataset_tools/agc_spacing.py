"""How far apart dataset frames are: by default, one dataset frame per env decision.

The atari env that plays a trained policy (lerobot-eval's `atari`, `lerobot_swinplus.game`) decides
every `ENV_FRAMESKIP` = 4 emulator frames, 15 decisions per second, and a policy that looks at two
screens (`n_obs_steps=2`) is trained on each dataset frame paired with the one before it. For those
pairs to be as far apart as the screens the policy sees in play, a dataset frame is one decision:

- an AGC release records every frame of the 60 Hz console: the default `--stride` is 4 (15 fps);
- the project's recorder (`agc-record`) writes one row per decision already; its folder holds
  `actors/<game>/` beside the AGC layout (`agc_layout.actors_path`): the default stride is 1, and
  the default fps 15.

A `--stride` that gives anything else (`--stride 1` on a release keeps 4 frames per decision) is
allowed, with one warning line. The fps defaults to the source's rows per second over the stride.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dataset_tools.agc_errors import AgcInputError
from dataset_tools.agc_layout import AGC_FPS

# Emulator frames per decision of the atari env: lerobot_swinplus.game.atari_env.DEFAULT_FRAMESKIP
# (tests/test_agc_games.py checks they agree; this layer imports nothing from lerobot_swinplus).
ENV_FRAMESKIP = 4


@dataclass(frozen=True)
class Spacing:
    """The stride and fps of a conversion, and what they mean for the source.

    Attributes:
        source: "release" (one row per 60 Hz frame) or "recording" (one row per decision).
        rows_per_decision: source rows per env decision (4, or 1 for a recording).
        warning: the warning line when the stride is not one frame per decision, else None.
    """

    stride: int
    fps: int
    source: str
    rows_per_decision: int
    warning: str | None


def is_recording(agc_root: Path, game: str) -> bool:
    """Whether `agc_root` was written by the project's recorder (it has `actors/<game>/`)."""
    return (Path(agc_root) / "actors" / game).is_dir()


def _warning(stride: int, spacing: int, source: str) -> str | None:
    if stride == spacing:
        return None
    what = (
        f"{spacing / stride:g} dataset frames per env decision"
        if stride < spacing
        else f"one dataset frame per {stride / spacing:g} env decisions"
    )
    return (
        f"NOT ONE FRAME PER DECISION: --stride {stride} on this {source} gives {what} (the atari env "
        f"decides every {ENV_FRAMESKIP} emulator frames; --stride {spacing} gives one frame per decision): "
        "frame pairs in training will be spaced unlike the screens a policy sees in play"
    )


def resolve_spacing(agc_root: Path, game: str, stride: int | None = None, fps: int | None = None) -> Spacing:
    """The stride (default: one frame per decision) and fps (default: source rows per second / stride).

    Raises:
        AgcInputError: a stride or fps below 1, or a default fps that is not a whole number.
    """
    recording = is_recording(agc_root, game)
    source, spacing = ("recording", 1) if recording else ("release", ENV_FRAMESKIP)
    rows_per_second = AGC_FPS // ENV_FRAMESKIP if recording else AGC_FPS
    if stride is not None and stride < 1:
        raise AgcInputError(f"--stride must be >= 1, got {stride}")
    warning = None if stride is None else _warning(stride, spacing, source)
    stride = spacing if stride is None else stride
    if fps is not None:
        if fps < 1:
            raise AgcInputError(f"--fps must be >= 1, got {fps}")
    elif rows_per_second % stride:
        raise AgcInputError(
            f"{rows_per_second} rows per second / stride {stride} is not a whole number of frames per "
            "second: pass --fps"
        )
    else:
        fps = rows_per_second // stride
    return Spacing(stride, fps, source, spacing, warning)
