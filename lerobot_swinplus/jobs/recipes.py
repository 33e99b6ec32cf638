"""The main job's recipes (`--scale`): how many demonstrations, steps and DAgger rounds, and the
policy flags, for each budget."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Recipe:
    """How a run is made: demonstrations, exploration, the policy, the training budget, DAgger."""

    description: str
    episodes: int  # expert episodes to record for training
    epochs: float  # round 0: passes over the expert frames (unless `steps` is set)
    policy_args: tuple[str, ...] = ()
    noise: float = 0.0  # probability of a random press while recording (labels stay the expert's)
    # Each screen the pixel-wise max of a decision's last N emulator frames, in the recording and in
    # every game the policy plays (agc-record --max-pool-frames, --env.max_pool_frames); 1: ALE v5's.
    max_pool_frames: int = 1
    batch_size: int = 16  # per lerobot-train process
    # lerobot-train processes (`accelerate launch`, data-parallel, one thread each).
    train_processes: int = 1
    record_max_steps: int | None = None  # cap on decisions per recorded episode (None: to game over)
    dagger_rounds: int = 0
    dagger_episodes: int = 8  # episodes recorded per round
    dagger_steps: int = 1000  # training steps per round
    workers: int = 2  # recording processes
    steps: int | None = None  # round-0 training steps; fixes the budget whatever the frames recorded
    # `fast_training_args()`: bf16 autocast where the hardware has bf16 (the same model and updates
    # within rounding).
    fast_training: bool = True
    # Episodes the last checkpoint plays (seeds ONPOLICY_SEED..) while the expert labels every state it
    # reaches: the on-policy agreement of the report (0: not measured).
    onpolicy_episodes: int = 10
    # Round-0 training runs side by side, one thread each, training seeds train_seed + k; each plays
    # `select_episodes` selection games (seeds SELECT_SEED.., apart from every other stage's) and the
    # job keeps the one that scores most (docs/quality.md, rows 42-42d: the better of two runs on 30
    # such games scored +155 +- 60 over the pair's mean, over five pairs). 1: one run, no selection.
    candidates: int = 1
    select_episodes: int = 30

    @property
    def effective_batch_size(self) -> int:
        """Samples per optimiser step over all lerobot-train processes."""
        return self.batch_size * self.train_processes

    def __post_init__(self) -> None:
        for name in (
            "episodes",
            "batch_size",
            "train_processes",
            "workers",
            "dagger_episodes",
            "dagger_steps",
            "candidates",
            "select_episodes",
            "max_pool_frames",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1, got {getattr(self, name)}")
        if self.candidates > 1 and self.train_processes > 1:
            raise ValueError(
                f"`candidates` ({self.candidates}) train side by side, one thread each: they exclude "
                f"`train_processes` > 1, got {self.train_processes}"
            )
        if self.onpolicy_episodes < 0:
            raise ValueError(f"`onpolicy_episodes` must be >= 0, got {self.onpolicy_episodes}")
        if self.epochs <= 0:
            raise ValueError(f"`epochs` must be > 0, got {self.epochs}")
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"`steps` must be >= 1, got {self.steps}")
        if self.dagger_rounds < 0:
            raise ValueError(f"`dagger_rounds` must be >= 0, got {self.dagger_rounds}")
        if not 0.0 <= self.noise <= 1.0:
            raise ValueError(f"`noise` must be in [0, 1], got {self.noise}")


# The measured recipe (docs/quality.md): no per-token LayerNorm, two frames, cosine learning rate,
# dropout 0.1 instead of Table 3's 0.5 (which leaves the model underfitted within the budget).
PLAYING_POLICY = (
    "--policy.token_norm=none",
    "--policy.n_obs_steps=2",
    "--policy.scheduler=cosine",
    "--policy.dropout=0.1",
)


# The default job's learning rate, on top of PLAYING_POLICY. Over the same 2,300 steps, training seeds
# 1000 / 1 / 2 scored 2,344 / 1,308 / 1,140 at Table 3's 3e-4, 2,443 / 2,184 / 1,249 at 6e-4 and
# 1,959 / 1,648 / 2,019 at 1e-3 (seeds 3 / 4 / 5: 1,363 / 1,681 / 1,583); the job itself at 1e-3
# scored 1,837 (and 1,461 in a run with code since reverted): mean 1,694 over eight runs against
# 1,597 over three (docs/quality.md rows 16-18, 26, 26b). Measured at this budget only: the long
# scale keeps 3e-4, as measured; swinplus-table4 takes each backbone's rate from its sweep
# (`table4.cells.SWEPT`: 1e-3 for Swin+).
DEFAULT_LR = ("--policy.optimizer_lr=0.001",)


def has_fast_bf16(device: str) -> bool:
    """Whether bf16 matmuls run faster than fp32 on `device`: CUDA with bf16, or a CPU with AMX or
    AVX-512 BF16. Without such hardware, bf16 autocast is emulated and was measured 10x slower than
    fp32 on a 2-core AVX2 machine (docs/performance.md)."""
    if device.startswith("cuda"):
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    cpu = torch.cpu
    return any(
        getattr(cpu, probe, lambda: False)()
        for probe in ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    )


def fast_training_args(device: str = "cpu") -> tuple[str, ...]:
    """The policy flags of the fast training path for `device` (docs/performance.md): lerobot's bf16
    autocast (`--policy.use_amp`) where the hardware has bf16; none without. Not the compiled step
    (`--policy.compile_model`) on any CPU measured: on AVX-512 BF16 it stepped no faster (130 against
    129 samples/s alone, `updt_s` 0.135 against 0.127 s in lerobot-train) after 140-154 s of
    compilation on a cold cache, and on AVX2 a whole run went no faster (64.0 against 66.2)."""
    if has_fast_bf16(device):
        return ("--policy.use_amp=true",)
    return ()


def playing_policy_args(backbone: str) -> tuple[str, ...]:
    """PLAYING_POLICY for `backbone`, with the flags that backbone accepts: the Decision Transformer
    reads its own context of frames instead of `n_obs_steps`. `token_norm=none` applies to every
    backbone: with the patch encoder's and the heads' LayerNorms, ViT stayed near chance at the
    table's budget as Swin+ did (docs/backbones.md, "The sweep")."""
    dropped = {"--policy.n_obs_steps"} if backbone == "dt" else set()
    return tuple(a for a in PLAYING_POLICY if a.split("=", 1)[0] not in dropped)


SCALES = {
    "default": Recipe(
        "the best recipe measured for a 25-minute budget on 2 CPU cores (docs/quality.md)",
        episodes=32,
        epochs=1.0,
        # ~0.5 epoch of the ~72,000 noise-free frames; 10 min at ~4 steps/s. At lr 1e-3, 3,000 steps scored no
        # more (seeds 1 / 2: 1,580 / 1,809 against 1,648 / 2,019; docs/quality.md rows 19, 19a), nor
        # did 3,300 in Table 4's protocol (+79 +- 257 over six paired seeds, rows 39-39e).
        steps=2300,
        # Three levers that each scored more alone without separating (docs/quality.md): a hidden patch
        # layer (`--policy.patch_hidden=128`, +103 +- 175 over eight paired seeds, rows 47-47g), no
        # exploration noise while recording (+250 +- 170 over six, rows 22-26c) and screens pooled over
        # two frames (+136 +- 101 over six, rows 48-48e). Together they scored +532 +- 148 over four
        # paired seeds, each seed higher (rows 49-49c); +539 +- 190 over six (rows 49d, 49e). Under the
        # other two, noise 0.1 scored -171 +- 182 against noise 0 over the same six (rows 52-52e).
        policy_args=PLAYING_POLICY + DEFAULT_LR + ("--policy.patch_hidden=128",),
        noise=0.0,
        max_pool_frames=2,
        # At lr 3e-4: a DAgger round (8 episodes, 900 steps, ~6 min) measured 2,195 after the round-0
        # checkpoint's 2,344, and it fits 25 min only with fewer round-0 steps (2,000 + the round: 1,420;
        # docs/quality.md rows 7-15). At lr 1e-3, a round of 16 policy episodes beside 8 expert ones
        # (~30 % the policy's frames, 1,000 steps) scored -587 +- 353 against the same steps on expert
        # frames alone, over four training seeds (rows 37-38c).
        dagger_rounds=0,
        dagger_episodes=8,
        dagger_steps=900,
    ),
    "long": Recipe(
        "the same recipe with a budget of <= 2 h (measured 93 min on 2 CPU cores): four times the "
        "demonstrations, 7x the steps, no DAgger round",
        episodes=128,
        epochs=1.0,
        steps=16000,  # ~1.2 epochs of the ~216,000 frames; 72 min at the ~3.7 steps/s measured
        # Not the default scale's three levers: with them (a noise-free recording pooled over two
        # frames, 293,503 frames, and the hidden patch layer; lr 3e-4, the same 16,000 steps) one draw
        # scored 1,762 against this recipe's 3,262, though its held-out accuracy rose from 0.782 to
        # 0.804 (docs/quality.md row 51).
        policy_args=PLAYING_POLICY,
        noise=0.1,
        # With 64 episodes, a DAgger round (16 episodes, 2,500 steps, ~17 min) scored 2,745 after its
        # round-0 checkpoint's 2,788 (docs/quality.md, rows 9, 9a): its time goes into demonstrations.
        dagger_rounds=0,
        dagger_episodes=16,
        dagger_steps=2500,
    ),
    # Table 3 / section 4.1: one frame, 9,216 frames (8 episodes cut at 1,152 decisions), 100 epochs.
    "paper": Recipe(
        "the paper's Table 3 configuration and data size (one frame, LayerNorm, no DAgger)",
        episodes=8,
        epochs=100.0,
        record_max_steps=1152,
    ),
    # For the tests: seconds, not minutes (the intro takes ~60 frozen decisions).
    "tiny": Recipe(
        "a miniature of the default recipe for the tests",
        episodes=2,
        epochs=1.0,
        policy_args=PLAYING_POLICY,
        noise=0.1,
        max_pool_frames=2,
        batch_size=8,
        record_max_steps=100,
        dagger_rounds=1,
        dagger_episodes=1,
        dagger_steps=3,
        workers=1,
        fast_training=False,  # fp32 on every host: the tests train the same numbers everywhere
        onpolicy_episodes=1,
    ),
}


def steps_for(frames: int, epochs: float, batch_size: int) -> int:
    return max(1, math.ceil(epochs * frames / batch_size))


def merge_policy_args(base: tuple[str, ...], extra: tuple[str, ...]) -> tuple[str, ...]:
    """`base` with each `--policy.FIELD=` of `extra` replacing the same field's flag."""
    merged = {a.split("=", 1)[0]: a for a in base}
    merged.update({a.split("=", 1)[0]: a for a in extra})
    return tuple(merged.values())
