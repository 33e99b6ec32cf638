"""The `atari` env config for lerobot-eval / lerobot-train (`--env.type=atari`).

    lerobot-eval --policy.path=OUT/checkpoints/last/pretrained_model --env.type=atari \
        --env.task=MsPacman-v5 --eval.n_episodes=30 --eval.batch_size=1 --policy.device=cpu

Protocol: ALE v5 defaults (frameskip 4, sticky actions 0.25, episodes up to 108,000 emulator frames
= 27,000 decisions) unless overridden by `--env.*`; lerobot-eval seeds episode `i` with `--seed + i`.

The checkpoint decides what the env must match. When `--policy.path` (a local folder or a hub id) is on
the command line, the env reads its `config.json`:
- action names: the policy outputs a class index; the env presses `action_names[index]` (looked up by
  name in the game's action set). The env adopts the policy's names unless `--env.action_names` was
  given, and refuses to start if that explicit list differs from the policy's;
- screen pooling: a policy trained on screens pooled over N emulator frames (`max_pool_frames`, which
  `agc-record --max-pool-frames` records and lerobot-train stores) plays on screens pooled the same
  way, unless `--env.max_pool_frames` was given (an explicit flag wins, with a warning if it differs).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGE

from dataset_tools.agc_layout import PAPER_ACTIONS, SCREEN_HEIGHT, SCREEN_WIDTH

from ..policy.saved_config import read_saved_config
from .atari_env import (
    ALE_MAX_FRAMES,
    DEFAULT_FPS,
    DEFAULT_FRAMESKIP,
    DEFAULT_MAX_POOL_FRAMES,
    register_atari_envs,
)

logger = logging.getLogger(__name__)


@EnvConfig.register_subclass("atari")
@dataclass
class AtariEnvConfig(EnvConfig):
    """ALE game through `gym_atari/<task>`; see the module docstring for the protocol.

    Attributes:
        task: ALE task without the `ALE/` prefix, e.g. `MsPacman-v5`.
        fps: frames per second of eval videos (60 Hz / frameskip).
        max_episode_steps: TimeLimit in decisions; None = `max_num_frames_per_episode // frameskip`.
        frameskip: emulator frames per decision.
        repeat_action_probability: ALE sticky-action probability (per emulator frame).
        full_action_space: use ALE's 18 actions instead of the game's minimal set.
        max_num_frames_per_episode: ALE's own episode cap in emulator frames.
        action_names: the policy's classes in index order (ALE names).
        obs_type: only `pixels` (`{"pixels": (210, 160, 3) uint8}` -> `observation.image`).
        episode_log_dir: when set, every seeded episode writes `seed_<seed>.npz` there: the classes
            pressed, the rewards, and a screen every `snapshot_every` decisions (see `episode_log`).
    """

    task: str | None = "MsPacman-v5"
    fps: int = DEFAULT_FPS
    max_episode_steps: int | None = None
    frameskip: int = DEFAULT_FRAMESKIP
    repeat_action_probability: float = 0.25
    full_action_space: bool = False
    max_num_frames_per_episode: int = ALE_MAX_FRAMES
    action_names: list[str] = field(default_factory=lambda: list(PAPER_ACTIONS))
    obs_type: str = "pixels"
    episode_log_dir: str | None = None
    snapshot_every: int = 250
    max_pool_frames: int = DEFAULT_MAX_POOL_FRAMES
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(1,)),
            "pixels": PolicyFeature(type=FeatureType.VISUAL, shape=(SCREEN_HEIGHT, SCREEN_WIDTH, 3)),
        }
    )
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "pixels": OBS_IMAGE})

    def __post_init__(self) -> None:
        self.action_names = [str(n) for n in self.action_names]
        self._follow_policy_on_cli()
        if self.obs_type != "pixels":
            raise ValueError(f"atari env supports obs_type='pixels' only, got {self.obs_type!r}")
        if self.frameskip < 1:
            raise ValueError(f"frameskip must be >= 1, got {self.frameskip}")
        if not 1 <= self.max_pool_frames <= self.frameskip:
            raise ValueError(
                f"max_pool_frames must be in [1, frameskip={self.frameskip}], got {self.max_pool_frames}"
            )
        if self.snapshot_every < 1:
            raise ValueError(f"snapshot_every must be >= 1, got {self.snapshot_every}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {self.max_episode_steps}")

    @property
    def time_limit(self) -> int:
        """The TimeLimit in decisions (env steps): `max_episode_steps`, else ALE's frame cap / frameskip."""
        if self.max_episode_steps is not None:
            return self.max_episode_steps
        return self.max_num_frames_per_episode // self.frameskip

    @property
    def gym_kwargs(self) -> dict:
        return {
            "action_names": tuple(self.action_names),
            "frameskip": self.frameskip,
            "repeat_action_probability": self.repeat_action_probability,
            "full_action_space": self.full_action_space,
            "max_num_frames_per_episode": self.max_num_frames_per_episode,
            "obs_type": self.obs_type,
            "render_mode": self.render_mode,
            "fps": self.fps,
            "episode_log_dir": self.episode_log_dir,
            "snapshot_every": self.snapshot_every,
            "max_pool_frames": self.max_pool_frames,
            # gym.make wraps the env in a TimeLimit (lerobot-eval reads its `_max_episode_steps`).
            "max_episode_steps": self.time_limit,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        # The ids are registered on import; this covers a registry that was cleared since.
        register_atari_envs()
        return super().create_envs(n_envs=n_envs, use_async_envs=use_async_envs)

    def _follow_policy_on_cli(self) -> None:
        """Adopt (or check against) the action names and the screen pooling of the `--policy.path`
        checkpoint, if any (module docstring).

        lerobot-eval builds the env before the policy and hands the env config, not the policy config,
        to the env factory; the policy path is on the command line though, which is the same place
        lerobot's own EvalPipelineConfig reads it from.
        """
        from lerobot.configs import parser

        saved = read_saved_config(parser.get_path_arg("policy")) or {}
        if names := saved.get("action_names"):
            policy_names = [str(n) for n in names]
            if parser.parse_arg("env.action_names") is None:
                if policy_names != self.action_names:
                    logger.info("atari env: using the policy's action names %s", policy_names)
                self.action_names = policy_names
            else:
                check_action_names(policy_names, self.action_names)
        if (pooled := saved.get("max_pool_frames")) is not None and int(pooled) != self.max_pool_frames:
            if parser.parse_arg("env.max_pool_frames") is None:
                logger.info("atari env: screens pooled over the policy's %d frames", int(pooled))
                self.max_pool_frames = int(pooled)
            else:
                logger.warning(
                    "atari env: --env.max_pool_frames=%d, but the policy was trained on screens pooled "
                    "over %d frames",
                    self.max_pool_frames,
                    int(pooled),
                )


def check_action_names(
    policy_names: list[str] | tuple[str, ...], env_names: list[str] | tuple[str, ...]
) -> None:
    """Fail loudly when the policy's class index would press a different button than it was trained on."""
    if list(policy_names) != list(env_names):
        raise ValueError(
            f"the policy's action names {list(policy_names)} differ from the env's {list(env_names)}: "
            "class indices would press the wrong buttons. Pass "
            f"--env.action_names='[{','.join(policy_names)}]' (or drop --env.action_names)."
        )
