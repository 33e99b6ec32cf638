"""The train / evaluate path that the main job and `swinplus-table4` share.

Every stage runs a real console script (`agc-record`, `agc-to-lerobot`, `lerobot-train`,
`lerobot-eval`) as a subprocess with its output in a log file, so the jobs exercise exactly what a
user runs. This module builds those command lines and reads their results back.
"""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from tqdm import tqdm

from dataset_tools.agc_errors import AgcError
from dataset_tools.agc_layout import AGC_FPS
from dataset_tools.agc_to_lerobot import available_trajectories

from ..data.cached_items import ENV_SWITCH as SCREEN_CACHE_SWITCH
from ..game import baseline_cache
from ..game.atari_env import DEFAULT_FRAMESKIP, DEFAULT_MAX_POOL_FRAMES
from ..game.baseline_cache import quiet_emulator
from ..game.worker_pool import worker_pool
from .console import shown

logger = logging.getLogger("swinplus")


def repo_id_of(game: str) -> str:
    """The dataset repo id a job gives `game`'s datasets (they stay local: `--dataset.root`)."""
    return f"local/{game}"


REPO_ID = repo_id_of("mspacman")


def screens(pool: int | None) -> str:
    """What a report says the policy's screens are, for `max_pool_frames` = `pool` (None: the atari
    env's and agc-record's default)."""
    pool = DEFAULT_MAX_POOL_FRAMES if pool is None else pool
    return (
        "each screen the last of its frames"
        if pool == 1
        else f"each screen the max of its last {pool} frames"
    )


def screen_pool(agc_root: Path | None, recorded: int | None = None) -> int | None:
    """The `max_pool_frames` a job's games and recordings must use: 1 for a policy trained on an AGC
    release (its screens are single console frames), else `recorded`, the pooling its own recording
    used (None: the env's and agc-record's default)."""
    return 1 if agc_root else recorded


# Processes for the expert's baseline games when nothing else runs (swinplus-table4's references).
BASELINE_WORKERS = 2


def spacing_args(agc_release: bool) -> list[str]:
    """agc-to-lerobot's flags that make one dataset frame one env decision (DEFAULT_FRAMESKIP
    emulator frames), so that `n_obs_steps` pairs frames as far apart in training as lerobot-eval's
    env does in play. An AGC release holds every 60 Hz emulator frame: keep every 4th
    (`--stride 4`, 15 fps). `agc-record` already writes one row per decision: keep them all at 15 fps."""
    if agc_release:
        return ["--stride", str(DEFAULT_FRAMESKIP)]
    return ["--fps", str(AGC_FPS // DEFAULT_FRAMESKIP)]


def agc_release_problem(root: Path, game: str = "mspacman") -> str | None:
    """Why `--agc-root root` cannot be trained on (both jobs check it before any work), or None: it
    must be an AGC release with >= 2 `game` trajectories, since lerobot-train's eval split holds one out."""
    try:
        ids = available_trajectories(root, game)
    except AgcError as e:
        return f"--agc-root {shown(root)} is not an AGC release: {e}"
    if len(ids) < 2:
        return f"--agc-root {shown(root)}: {len(ids)} {game} trajectory, need >= 2 (one is held out)"
    return None


def bin_path(name: str) -> str:
    """A console script of this environment (next to the running interpreter), else from PATH."""
    local = Path(sys.executable).parent / name
    return str(local) if local.exists() else name


def stage_env(threads: int | None = None) -> dict[str, str]:
    """The stages' environment: offline, no wandb, the screen cache on (`data.cached_items`; the
    convert stage builds it), and `threads` for OpenMP and MKL where given."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", SCREEN_CACHE_SWITCH: "1"}
    if threads:
        env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = str(threads)
    return env


def start(cmd: list[str], log_file: Path, threads: int | None = None) -> subprocess.Popen:
    """Start a stage in the background, its output going to `log_file` (whose first line is the
    command). Once the job is stopping (`stop_all`), it starts nothing and raises KeyboardInterrupt: a
    stage thread between two commands must not start one that nobody stops."""
    logger.debug("$ %s", " ".join(cmd))
    with _LIVE_LOCK:
        if _STOPPING.is_set():
            raise KeyboardInterrupt
        with open(log_file, "w") as f:
            f.write(f"$ {' '.join(cmd)}\n")
            f.flush()
            proc = subprocess.Popen(
                cmd, stdout=f, stderr=subprocess.STDOUT, text=True, env=stage_env(threads)
            )
        _LIVE.add(proc)
    return proc


# The stages running now, stopped by `stop_all` when the job is interrupted; the lock makes starting a
# stage and stopping them all exclude each other.
_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()


# Set once the job stops its stages: a stage that ends with an error after that was stopped, and
# `finish` says so (stages in threads, round 0's candidates, learn of the interruption only that way).
_STOPPING = threading.Event()


def stop_all(timeout: float = 30.0) -> None:
    """Stop every running stage with SIGTERM, then kill what is still running after `timeout` seconds.
    The project's own scripts unwind on SIGTERM as on Ctrl-C (agc-record removes its unfinished
    episodes); lerobot's end. Not SIGINT: a job started in the background of a non-interactive shell
    (nohup, CI) inherits SIGINT ignored, and its lerobot-train then trained on to the end."""
    with _LIVE_LOCK:
        _STOPPING.set()
        for proc in list(_LIVE):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
    for proc in list(_LIVE):
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        _LIVE.discard(proc)


def allow_starts() -> None:
    """Undo `stop_all`'s hold on new stages, once every thread that ran the stopped ones has ended (a
    process that goes on after a failed job, such as a test session, may run more)."""
    _STOPPING.clear()


@contextmanager
def side_by_side(workers: int, name: str) -> Iterator[ThreadPoolExecutor]:
    """A thread pool for stages that run side by side (Table 4's cells, a job's candidates). When the
    block ends in an error or an interruption, the queued stages never start and the running ones'
    commands are stopped (`stop_all`), so that nothing of the job outlives it; on leaving, every
    thread has ended and stages may start again (`allow_starts`)."""
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=name)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        stop_all()
        raise
    finally:
        pool.shutdown(wait=True)
        allow_starts()


def gather[T](futures: list[Future[T]]) -> list[T]:
    """The futures' results in order, raising the first failure as soon as it happens rather than
    after the others have finished. Waited on in slices: a wait without a timeout would hold off
    SIGTERM's KeyboardInterrupt in the main thread until every future had finished."""
    while not all(f.done() for f in futures):
        wait(futures, timeout=0.5, return_when=FIRST_EXCEPTION)
        if failed := next((f for f in futures if f.done() and f.exception()), None):
            raise failed.exception()
    return [f.result() for f in futures]


def resume_command(program: str, argv: list[str]) -> str:
    """The command that continues an interrupted `program` run: the same flags with `--resume` in
    place of any `--overwrite`."""
    return " ".join([program, *(a for a in argv if a not in ("--overwrite", "--resume")), "--resume"])


def finish(proc: subprocess.Popen, log_file: Path) -> str:
    """Wait for a stage; fail with the command's name and the last lines of its log on error, or raise
    KeyboardInterrupt if it ended so because the job is stopping (`stop_all`)."""
    code = proc.wait()
    _LIVE.discard(proc)
    text = log_file.read_text()
    if code != 0:
        if _STOPPING.is_set():
            raise KeyboardInterrupt
        raise SystemExit(
            f"{Path(proc.args[0]).name} failed (exit {code}); the last lines of {shown(log_file)}:\n{log_tail(text)}"
        )
    return text


def log_tail(text: str, lines: int = 25) -> str:
    """The last `lines` non-empty lines of a log, each progress-bar line reduced to its last redraw."""
    rows = [row.rsplit("\r", 1)[-1] for row in text.split("\n")]
    return "\n".join([r for r in rows if r.strip()][-lines:])


def run(cmd: list[str], log_file: Path, threads: int | None = None) -> str:
    return finish(start(cmd, log_file, threads), log_file)


# lerobot-train's loader-worker start method for every job here (see train_command).
WORKER_CONTEXT = ("--dataloader_multiprocessing_context=fork",)


def accelerate_launch(processes: int) -> list[str]:
    """The `accelerate launch` prefix that runs a console script in `processes` data-parallel processes
    (LeRobot's path; gloo on the CPU, mixed precision left to the policy's `use_amp`); none for one."""
    if processes <= 1:
        return []
    return [
        bin_path("accelerate"),
        "launch",
        "--multi_gpu",
        f"--num_processes={processes}",
        "--num_machines=1",
        "--mixed_precision=no",
        "--dynamo_backend=no",
    ]


def train_command(
    dataset: Path,
    out: Path,
    steps: int,
    batch_size: int,
    seed: int,
    log_freq: int,
    policy_args: tuple[str, ...] | list[str] = (),
    *,
    init: Path | None = None,
    repo_id: str = REPO_ID,
    eval_split: float = 0.0,
    processes: int = 1,
    max_pool_frames: int | None = None,
) -> list[str]:
    """`lerobot-train` on `dataset`: a new `--policy.type=swinplus` with `policy_args`, or, with `init`,
    training continued from that checkpoint (`--policy.path`, its config and preprocessor kept).
    `max_pool_frames`, the dataset's screen pooling, goes into a new policy's config (None: the
    config's default, the env's). One loader worker per process and one checkpoint at the end. With
    `processes` > 1 it runs under `accelerate launch` (LeRobot's data-parallel path, gloo on the CPU;
    run it with one thread per process), each process drawing `batch_size` samples per step."""
    pool = [] if max_pool_frames is None else [f"--policy.max_pool_frames={max_pool_frames}"]
    policy = [f"--policy.path={init}"] if init else ["--policy.type=swinplus", *pool, *policy_args]
    split = [f"--dataset.eval_split={eval_split}"] if eval_split else []
    return [
        *accelerate_launch(processes),
        bin_path("lerobot-train"),
        *policy,
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset}",
        *split,
        "--policy.device=cpu",
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--batch_size={batch_size}",
        "--num_workers=1",
        # lerobot 0.6.1 starts its loader workers with spawn, and a spawned worker imports none of the
        # plugins, so it reads the dataset without the plugin's one-column reads (`column_reads`): a
        # dt sample, with 35 rewards in its window, took ~130 ms there against ~13 ms with them. A
        # forked worker inherits them. The items are the same either way (tests/test_column_reads.py).
        *WORKER_CONTEXT,
        f"--log_freq={log_freq}",
        f"--save_freq={steps}",
        f"--seed={seed}",
    ]


def checkpoint_of(train_dir: Path) -> Path:
    """The `pretrained_model/` folder lerobot-train leaves as its last checkpoint."""
    return train_dir / "checkpoints" / "last" / "pretrained_model"


def eval_command(
    ckpt: Path,
    eval_dir: Path,
    episodes: int,
    seed: int,
    max_episode_steps: int | None = None,
    batch_size: int = 1,
    episode_log_dir: Path | None = None,
    max_pool_frames: int | None = None,
    task: str = "MsPacman-v5",
) -> list[str]:
    """`lerobot-eval` with the project's game protocol: the ALE `task` through `--env.type=atari`,
    episode i reset with seed `seed + i` (whatever `batch_size`, lerobot-eval's vector envs), full
    games unless `max_episode_steps`; with `episode_log_dir` the env logs every episode there
    (`envs.episode_log`); `max_pool_frames` overrides the env's screen pooling (`screen_pool`)."""
    cap = [f"--env.max_episode_steps={max_episode_steps}"] if max_episode_steps else []
    if episode_log_dir is not None:
        cap.append(f"--env.episode_log_dir={episode_log_dir}")
    if max_pool_frames is not None:
        cap.append(f"--env.max_pool_frames={max_pool_frames}")
    return [
        bin_path("lerobot-eval"),
        f"--policy.path={ckpt}",
        "--env.type=atari",
        f"--env.task={task}",
        f"--eval.n_episodes={episodes}",
        f"--eval.batch_size={min(batch_size, episodes)}",
        # The games in this process, one after another: lerobot's default, a process per game
        # (AsyncVectorEnv), took 111 s to start 30 of them and played slower on 2 cores
        # (docs/performance.md).
        "--eval.use_async_envs=false",
        "--policy.device=cpu",
        f"--output_dir={eval_dir}",
        f"--seed={seed}",
        *cap,
    ]


def eval_scores(eval_dir: Path) -> list[float]:
    """Per-episode game scores of a lerobot-eval run (0.6.1: `per_task[0].metrics.sum_rewards[i]`)."""
    info = json.loads((eval_dir / "eval_info.json").read_text())
    return [float(r) for r in info["per_task"][0]["metrics"]["sum_rewards"]]


_METRIC = re.compile(r"(\w+):(-?[0-9.]+(?:e-?\d+)?)\b")


def parse_train_log(text: str, log_freq: int, first_step: int = 0) -> list[dict[str, float]]:
    """The metrics of every `step:` line lerobot-train logs (loss, loss_h*, acc_h*, acc); `first_step`
    offsets the steps of a continued run."""
    rows = []
    for line in text.splitlines():
        if " step:" not in line or "loss_h0:" not in line:
            continue
        metrics = {k: float(v) for k, v in _METRIC.findall(line.split(" step:", 1)[1]) if k != "smpl"}
        metrics["step"] = float(first_step + log_freq * (len(rows) + 1))  # lerobot prints "1K"
        rows.append(metrics)
    return rows


def score_stats(scores: list[float]) -> dict[str, float]:
    a = np.asarray(scores, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
        "n": len(a),
    }


def baseline_scores(
    agent: str,
    seeds: list[int],
    env_kwargs: dict,
    progress: bool = True,
    workers: int = 1,
    cache: bool = True,
) -> list[float]:
    """`agent`'s ("random" or "expert") score on each seed with the evaluation protocol, in seed order.

    A game whose key (agent, seed, settings, code, libraries: `baseline_cache`) the shipped table or
    the user cache holds is served from there, not played (its score is the same, see
    `baseline_cache`); the others are played, `workers` > 1 in that many processes (each game is
    seeded on its own, so the scores do not depend on `workers`), and stored. `cache=False` plays
    every game and stores nothing. Only a played game writes an episode log (`episode_log_dir`)."""
    known = {s: baseline_cache.lookup(agent, s, env_kwargs) for s in seeds} if cache else {}
    to_play = list(dict.fromkeys(s for s in seeds if known.get(s) is None))
    if cache and len(to_play) < len(seeds):
        served = len(seeds) - len(to_play)
        logger.info("%s agent: %d of %d games served from the baseline cache", agent, served, len(seeds))
    bar = dict(total=len(to_play), desc=f"{agent} agent", unit="episode", disable=not progress)
    if workers <= 1 or len(to_play) <= 1:
        played = [baseline_cache.play(agent, s, env_kwargs) for s in tqdm(to_play, **bar)]
    else:
        with worker_pool(workers, quiet_emulator) as pool:
            n = len(to_play)
            played = list(tqdm(pool.map(baseline_cache.play, [agent] * n, to_play, [env_kwargs] * n), **bar))
    for entry in played:
        if cache:
            baseline_cache.store(entry)
        known[entry["seed"]] = entry
    return [float(known[s]["score"]) for s in seeds]


def dataset_size(root: Path) -> dict:
    info = json.loads((root / "meta" / "info.json").read_text())
    return {"frames": info["total_frames"], "episodes": info["total_episodes"], "fps": info["fps"]}
