"""README's "Typical use" is the default recipe: its agc-record, agc-to-lerobot, lerobot-train and
lerobot-eval lines must carry the flags that `swinplus-pipeline --scale default` passes to the same
programs. The job's command lines are taken from its own stages (`record_stage`, `convert_stage`,
`train_stage`, `evaluate_stage`) with the programs not started, so a change to `SCALES["default"]`
or to how the stages build their commands fails here until README follows."""

from __future__ import annotations

import json
import re
import shlex
from dataclasses import replace
from pathlib import Path

import pytest
from lerobot.configs.eval import EvalPipelineConfig
from lerobot.configs.train import TrainPipelineConfig

from dataset_tools.agc_to_lerobot import build_parser as convert_parser
from lerobot_swinplus.game.record_cli import build_parser as record_parser
from lerobot_swinplus.jobs.commands import SCREEN_CACHE_SWITCH, checkpoint_of, stage_env
from lerobot_swinplus.jobs.pipeline import cli, evaluate_stages, record_stages, train_stages
from lerobot_swinplus.jobs.recipes import SCALES, Recipe, merge_policy_args
from lerobot_swinplus.jobs.run_folder import Job

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = ("agc-record", "agc-to-lerobot", "lerobot-train", "lerobot-eval")

# What may differ between README's lines and the job's: where things are written and read, what is
# logged, and (agc-record) the no-op phases, which the job limits to 0-2 because its held-out episode,
# which README's recipe does not record, takes phase 3.
IGNORED = {
    "agc-record": {"output", "noop_phases", "no_progress"},
    "agc-to-lerobot": {"agc_root", "output"},
    "lerobot-train": {"--dataset.root", "--output_dir", "--log_freq", "--save_freq"},
    "lerobot-eval": {"--policy.path", "--output_dir", "--env.episode_log_dir"},
}
# lerobot's own defaults, for a `--seed` README leaves out.
LEROBOT_DEFAULTS = {
    "lerobot-train": {"--seed": str(TrainPipelineConfig.seed)},
    "lerobot-eval": {"--seed": str(EvalPipelineConfig.seed)},
}


def readme_lines() -> dict[str, tuple[dict[str, str], list[str]]]:
    """The first line of each program in README's "Typical use" code block: the environment
    variables it sets before the program (`NAME=value lerobot-train ...`) and its argv."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Typical use\n", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block, "README's Typical use has no bash block"
    lines: dict[str, tuple[dict[str, str], list[str]]] = {}
    for line in block[1].replace("\\\n", " ").splitlines():
        argv = shlex.split(line, comments=True)
        env = {}
        while argv and re.fullmatch(r"[A-Za-z_]\w*=.*", argv[0]):
            name, value = argv.pop(0).split("=", 1)
            env[name] = value
        if argv and argv[0] in PROGRAMS:
            lines.setdefault(argv[0], (env, argv))
    assert set(lines) == set(PROGRAMS), f"README's Typical use lacks {set(PROGRAMS) - set(lines)}"
    return lines


def readme_commands() -> dict[str, list[str]]:
    """The first line of each program in README's "Typical use" code block, as argv."""
    return {program: argv for program, (_, argv) in readme_lines().items()}


def job_commands(recipe: Recipe, out: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, list[str]]:
    """The command lines the main job's round 0 and evaluation start for `recipe` (default flags
    otherwise), without the fast-training flags that only machines with bf16 hardware get."""
    args = cli.parse_args(["--output", str(out)])
    job = Job(out, recipe, args)
    job.logs.mkdir(parents=True)
    started: list[list[str]] = []

    def start(cmd: list[str], log: Path, threads: int | None = None) -> list[str]:
        started.append(cmd)
        return cmd

    def run(cmd: list[str], log: Path, threads: int | None = None) -> str:
        started.append(cmd)
        return ""

    summary = {"episodes": recipe.episodes, "mean_score": 0.0, "training_frames": 1, "frozen": 0}
    monkeypatch.setattr(record_stages, "start", start)
    monkeypatch.setattr(record_stages, "finish", lambda proc, log: json.dumps(summary))
    monkeypatch.setattr(record_stages, "run", run)
    monkeypatch.setattr(
        record_stages, "dataset_size", lambda root: {"frames": 1000, "episodes": 1, "fps": 15}
    )
    monkeypatch.setattr(record_stages.screen_cache, "image_keys", lambda root: ["observation.image"])
    monkeypatch.setattr(record_stages.screen_cache, "ensure", lambda *a, **kw: None)
    monkeypatch.setattr(train_stages, "run", run)
    monkeypatch.setattr(train_stages, "fast_training_args", lambda device="cpu": ())
    monkeypatch.setattr(evaluate_stages, "start", start)
    monkeypatch.setattr(evaluate_stages, "finish", lambda proc, log: "")
    monkeypatch.setattr(evaluate_stages, "eval_scores", lambda eval_dir: [0.0] * args.eval_episodes)
    monkeypatch.setattr(evaluate_stages, "baseline_scores", lambda agent, seeds, *a, **kw: [0.0] * len(seeds))

    ckpt, _, _ = train_stages.behaviour_cloning_stage(job)
    evaluate_stages.evaluate_stage(job, ckpt)
    by_name: dict[str, list[list[str]]] = {}
    for cmd in started:
        by_name.setdefault(Path(cmd[0]).name, []).append(cmd)
    record = [c for c in by_name["agc-record"] if c[c.index("--output") + 1] == str(job.demos)]
    convert = [c for c in by_name["agc-to-lerobot"] if c[c.index("--output") + 1] == str(job.dataset(0))]
    assert len(record) == len(convert) == len(by_name["lerobot-train"]) == len(by_name["lerobot-eval"]) == 1
    return {
        "agc-record": record[0],
        "agc-to-lerobot": convert[0],
        "lerobot-train": by_name["lerobot-train"][0],
        "lerobot-eval": by_name["lerobot-eval"][0],
    }


def flags(program: str, argv: list[str]) -> dict[str, object]:
    """A command's settings: the program's own parse for agc-record and agc-to-lerobot (so that a
    flag left out means its default), lerobot's `--name=value` pairs otherwise."""
    if program in ("agc-record", "agc-to-lerobot"):
        parser = record_parser() if program == "agc-record" else convert_parser()
        parsed = vars(parser.parse_args(argv[1:]))
    else:
        bad = [a for a in argv[1:] if not a.startswith("--") or "=" not in a]
        assert not bad, f"{program}: not --name=value: {bad}"
        parsed = {**LEROBOT_DEFAULTS[program], **dict(a.split("=", 1) for a in argv[1:])}
    return {k: v for k, v in parsed.items() if k not in IGNORED[program]}


def differences(readme: dict[str, list[str]], job: dict[str, list[str]]) -> list[str]:
    """`program: setting README X, the job Y` for every setting where the two disagree."""
    out = []
    for program in PROGRAMS:
        ours, theirs = flags(program, readme[program]), flags(program, job[program])
        for key in sorted(set(ours) | set(theirs)):
            if ours.get(key) != theirs.get(key):
                out.append(f"{program}: {key} README {ours.get(key)!r}, the job {theirs.get(key)!r}")
    return out


def test_the_pipelines_default_is_the_default_scale() -> None:
    assert cli.recipe_from(cli.parse_args([])) == SCALES["default"]


def test_typical_use_runs_the_default_recipe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    recipe = SCALES["default"]
    readme = readme_commands()
    job = job_commands(recipe, tmp_path / "run", monkeypatch)
    assert differences(readme, job) == []
    # README's training line reads the screen cache, as the job's stages do (`stage_env`).
    train_env = readme_lines()["lerobot-train"][0]
    assert train_env == {SCREEN_CACHE_SWITCH: stage_env()[SCREEN_CACHE_SWITCH]}
    # The same, said the way the recipe says it.
    train = dict(a.split("=", 1) for a in readme["lerobot-train"][1:])
    policy = {f"{k}={v}" for k, v in train.items() if k.startswith("--policy.")}
    assert policy - set(recipe.policy_args) == {
        "--policy.type=swinplus",
        f"--policy.max_pool_frames={recipe.max_pool_frames}",
        "--policy.device=cpu",
    }
    assert set(recipe.policy_args) <= policy
    assert (train["--steps"], train["--batch_size"]) == (str(recipe.steps), str(recipe.batch_size))
    record = record_parser().parse_args(readme["agc-record"][1:])
    assert (record.episodes, record.noise) == (recipe.episodes, recipe.noise)
    assert (record.max_pool_frames, record.workers) == (recipe.max_pool_frames, recipe.workers)
    # README plays the checkpoint its lerobot-train line writes.
    played = dict(a.split("=", 1) for a in readme["lerobot-eval"][1:])["--policy.path"]
    assert played == str(checkpoint_of(Path(train["--output_dir"])))


@pytest.mark.parametrize(
    "change",
    [
        {"steps": 2400},
        {"batch_size": 32},
        {"episodes": 64},
        {"noise": 0.1},
        {"max_pool_frames": 1},
        {"workers": 1},
        {"policy_args": ("--policy.dropout=0.2",)},
        {"policy_args": ("--policy.patch_hidden=0",)},
    ],
    ids=lambda change: ",".join(f"{k}={v}" for k, v in change.items()),
)
def test_a_changed_recipe_no_longer_matches_readme(
    change: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The check above is not vacuous: the default recipe with one thing changed disagrees with README."""
    recipe = SCALES["default"]
    if "policy_args" in change:
        change = {"policy_args": merge_policy_args(recipe.policy_args, change["policy_args"])}
    job = job_commands(replace(recipe, **change), tmp_path / "run", monkeypatch)
    assert differences(readme_commands(), job)
