"""The baseline cache: a reused score is the score a replay gives, its key holds everything the score
depends on, a miss is played once and stored atomically, and a damaged file is named, not trusted."""

from __future__ import annotations

import ast
import functools
import json
import os
import re
import shutil
from argparse import Namespace
from pathlib import Path

import pytest

from lerobot_swinplus.game import baseline_cache as bc
from lerobot_swinplus.game import baseline_key as bk
from lerobot_swinplus.game import expert as expert_pkg

REBUILD = "python -m lerobot_swinplus.game.baseline_cache --build"
MAIN_JOB_SEEDS = range(1000, 1030)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty user cache of this test's own."""
    monkeypatch.setenv(bc.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def plays(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, int]]:
    """Every game actually played, as (agent, seed); the real play functions still play it."""
    played: list[tuple[str, int]] = []

    def counting(agent, real):
        @functools.wraps(real)  # keeps the signature, whose defaults are part of the key
        def play(seed, **kwargs):
            played.append((agent, seed))
            return real(seed=seed, **kwargs)

        return play

    monkeypatch.setattr(expert_pkg, "play_random_episode", counting("random", expert_pkg.play_random_episode))
    monkeypatch.setattr(expert_pkg, "play_expert_episode", counting("expert", expert_pkg.play_expert_episode))
    return played


def test_the_shipped_table_is_current_and_replays_exactly() -> None:
    """The table holds both agents on the main job's seeds under this checkout's code and libraries, and
    replaying some of its games (with the settings the entry states) gives exactly its entry."""
    table = bc.shipped_table()
    assert table, f"no shipped table at {bc.table_path()}: build it with `{REBUILD}`"
    for agent in bc.AGENTS:
        lacking = bc.missing(agent, MAIN_JOB_SEEDS, {})
        if lacking:
            pytest.fail(
                f"the shipped table lacks the {agent}'s games on seeds {lacking} under the current code "
                f"and libraries (a source file or a version changed?): rebuild it with `{REBUILD}`"
            )
    current = [bc.lookup(a, s, {}) for a in bc.AGENTS for s in MAIN_JOB_SEEDS]
    random = sorted((e for e in current if e["agent"] == "random"), key=lambda e: e["length"])[:3]
    shortest_expert = min((e for e in current if e["agent"] == "expert"), key=lambda e: e["length"])
    for entry in [*random, shortest_expert]:
        again = bc.play(entry["agent"], entry["seed"], entry["env"])
        # The entry's full settings name the same game as the main job's `{}`: the same key.
        assert again == entry, (entry["agent"], entry["seed"])


def test_the_key_changes_with_every_part_and_only_with_them(tmp_path: Path, monkeypatch) -> None:
    base = bc.key_parts("expert", 1000, {})
    sources, versions = base["sources"], base["versions"]
    planner = "lerobot_swinplus/game/expert/planner.py"
    variants = [
        bc.key_parts("random", 1000, {}),
        bc.key_parts("expert", 1001, {}),
        bc.key_parts("expert", 1000, {"max_episode_steps": 100}),
        bc.key_parts("expert", 1000, {"repeat_action_probability": 0.0}),
        bc.key_parts("expert", 1000, {"frameskip": 2}),
        bc.key_parts("expert", 1000, {}, sources={**sources, planner: "0" * 64}),
        bc.key_parts(
            "expert", 1000, {}, sources={**sources, "lerobot_swinplus/game/expert/new.py": "0" * 64}
        ),
        bc.key_parts("expert", 1000, {}, versions={**versions, "numpy": "9.9.9"}),
        bc.key_parts("expert", 1000, {}, versions={**versions, "ale_py": "0.0.1"}),
    ]
    keys = [bc.key_of(p) for p in [base, *variants]]
    assert len(set(keys)) == len(keys)
    # Where and how densely a game is logged, and spelling out a default, name the same game.
    same = [
        {"episode_log_dir": str(tmp_path), "snapshot_every": 7},
        {"frameskip": 4, "repeat_action_probability": 0.25, "max_episode_steps": None},
        {"action_names": ("UP", "RIGHT", "LEFT", "DOWN")},
    ]
    assert {bc.key_of(bc.key_parts("expert", 1000, kw)) for kw in same} == {keys[0]}

    # The hashes are those of the files on disk: one changed byte in a copy of the sources re-keys.
    root = tmp_path / "code"
    for name in sources:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(bk._code_root() / name, root / name)
    monkeypatch.setattr(bk, "_code_root", lambda: root)
    bk.source_hashes.cache_clear()
    try:
        assert bk.source_hashes() == sources
        (root / planner).write_text((root / planner).read_text() + "\n")
        bk.source_hashes.cache_clear()
        changed = bk.source_hashes()
        assert changed[planner] != sources[planner] and {**changed, planner: sources[planner]} == sources
        assert bc.key_of(bc.key_parts("expert", 1000, {})) != keys[0]
    finally:
        bk.source_hashes.cache_clear()


def test_the_hashed_sources_hold_every_project_module_the_agents_import() -> None:
    """Every project module imported by a hashed file is hashed too (package `__init__`s aside, see
    `SOURCE_PATTERNS`), so no code an episode runs can change without changing the key."""
    root, hashed = bk._code_root(), set(bk.source_files())
    assert "lerobot_swinplus/game/expert/planner.py" in hashed and "dataset_tools/agc_layout.py" in hashed
    for name in sorted(hashed):
        package = name.rsplit("/", 1)[0].split("/")
        for node in ast.walk(ast.parse((root / name).read_text())):
            if isinstance(node, ast.ImportFrom):
                base = package[: len(package) - node.level + 1] if node.level else []
                module = [*base, *(node.module.split(".") if node.module else [])]
                candidates = [module + [a.name] for a in node.names] + [module]
            elif isinstance(node, ast.Import):
                candidates = [a.name.split(".") for a in node.names]
            else:
                continue
            for c in candidates:
                rel = "/".join(c) + ".py"
                if c[0] in ("lerobot_swinplus", "dataset_tools") and (root / rel).is_file():
                    assert rel in hashed, f"{name} imports {rel}, which the key does not hash"


def test_a_miss_is_played_once_stored_atomically_then_served(cache: Path, plays, tmp_path: Path) -> None:
    from lerobot_swinplus.jobs.commands import baseline_scores

    env = {"max_episode_steps": 40}  # not in the shipped table: a miss
    first = baseline_scores(
        "random", [1000, 1001], {**env, "episode_log_dir": tmp_path / "a"}, progress=False
    )
    assert plays == [("random", 1000), ("random", 1001)]
    files = sorted(cache.iterdir())
    assert [f.name.split("-")[:2] for f in files] == [["random", "seed1000"], ["random", "seed1001"]]
    for f, score in zip(files, first, strict=True):
        entry = json.loads(f.read_text())
        assert entry["score"] == score and entry["length"] == 40 == sum(entry["action_counts"])
        assert entry["env"]["max_episode_steps"] == 40 and "episode_log_dir" not in entry["env"]
        assert set(entry["sources"]) == set(bk.source_files()) and entry["versions"] == bk.library_versions()
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["seed_1000.npz", "seed_1001.npz"]

    again = baseline_scores(
        "random", [1001, 1000], {**env, "episode_log_dir": tmp_path / "b"}, progress=False
    )
    assert again == first[::-1] and len(plays) == 2  # served: not played, so no episode log either
    assert not (tmp_path / "b").exists()
    assert (
        baseline_scores("random", [1000], env, progress=False, cache=False) == first[:1] and len(plays) == 3
    )


def test_a_store_is_all_or_nothing(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    entry = bc.play("random", 1002, {"max_episode_steps": 20})
    moves = []
    real_replace = os.replace

    def replace(src, dst):
        moves.append((Path(src), Path(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    path = bc.store(entry)
    # Written beside its final name under a hidden temporary name, then renamed in one step.
    assert moves == [(moves[0][0], path)] and moves[0][0].parent == path.parent
    assert moves[0][0].name.startswith(".") and json.loads(path.read_text()) == entry

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    path.unlink()
    assert bc.store(entry) is None  # warned, not raised: the score in hand is exact
    assert list(cache.iterdir()) == []  # neither the entry nor a temporary file is left behind


def test_a_damaged_cache_file_raises_naming_it(cache: Path, plays) -> None:
    env = {"max_episode_steps": 20}
    bc.score("random", 1003, env)
    (path,) = cache.iterdir()
    good = json.loads(path.read_text())
    damaged = {
        "truncated": path.read_text()[:50],
        "another game's parts": json.dumps({**good, "seed": 1004}),
        "a length its counts do not add up to": json.dumps({**good, "length": good["length"] + 1}),
        "a missing score": json.dumps({k: v for k, v in good.items() if k != "score"}),
    }
    for what, text in damaged.items():
        path.write_text(text)
        with pytest.raises(bc.BaselineCacheError, match=re.escape(str(path))):
            bc.lookup("random", 1003, env)
        with pytest.raises(bc.BaselineCacheError, match="delete"):
            bc.score("random", 1003, env)
        assert len(plays) == 1, what  # never silently replayed over


def test_the_evaluate_stage_serves_cached_baselines_and_keeps_their_action_shares(
    cache: Path, plays, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A second job on the same seeds plays no baseline game, gives lerobot-eval every core, reports
    the same scores and the same expert / random action distribution (from the cache entries: the
    served games have no episode log)."""
    from lerobot_swinplus.jobs.pipeline import evaluate_stages as ps
    from lerobot_swinplus.jobs.recipes import SCALES
    from lerobot_swinplus.jobs.run_folder import Job

    threads_given = []

    def start(cmd: list[str], log: Path, threads: int | None = None) -> None:
        threads_given.append(threads)
        log.write_text("")

    monkeypatch.setattr(ps, "eval_command", lambda *a, **kw: ["lerobot-eval"])
    monkeypatch.setattr(ps, "start", start)
    monkeypatch.setattr(ps, "finish", lambda proc, log: "")
    monkeypatch.setattr(ps, "eval_scores", lambda eval_dir: [100.0, 200.0])
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "config.json").write_text(json.dumps({"action_names": ["UP", "RIGHT", "LEFT", "DOWN"]}))
    args = Namespace(
        seed=1000,
        eval_episodes=2,
        expert_episodes=None,
        max_episode_steps=30,
        eval_batch_size=2,
        agc_root=None,
        game="mspacman",
    )
    results = []
    for run in ("first", "second"):
        job = Job(tmp_path / run, SCALES["tiny"], args)  # its screen pooling reaches lerobot-eval
        job.logs.mkdir(parents=True)
        scores = ps.evaluate_stage(job, ckpt)
        results.append((scores, ps.watch_stage(job, ckpt, scores)["actions"]))
    assert sorted(plays) == [("expert", 1000), ("expert", 1001), ("random", 1000), ("random", 1001)]
    assert threads_given == [1, None]  # played beside lerobot-eval, then all served
    assert not (tmp_path / "second" / "episodes").exists()
    (first, first_actions), (second, second_actions) = results
    assert first == second and first["policy"] == [100.0, 200.0]
    assert set(first_actions) == {"expert", "random"} and first_actions == second_actions


def test_a_build_adds_games_and_drops_stale_ones(cache: Path, plays, tmp_path: Path) -> None:
    table = tmp_path / "table.json"
    env = {"max_episode_steps": 10}
    bc.build_table([1000], env, table, agents=["random"])
    built = json.loads(table.read_text())["entries"]
    stale_parts = bc.key_parts(
        "random", 1001, env, sources={"lerobot_swinplus/game/expert/planner.py": "0" * 64}
    )
    stale = {**built[0], **stale_parts, "key": bc.key_of(stale_parts)}
    table.write_text(json.dumps({"entries": [*built, stale]}))
    bc.build_table([1002], env, table, agents=["random"])
    assert [e["seed"] for e in json.loads(table.read_text())["entries"]] == [1000, 1002]
    assert plays == [("random", 1000), ("random", 1002)]
    assert (
        bc.main(
            [
                "--build",
                "--seeds",
                "1000,1002",
                "--agents",
                "random",
                "--max-episode-steps",
                "10",
                "--output",
                str(table),
            ]
        )
        == 0
    )
    assert len(plays) == 2 and bc.parse_seeds("1000-1002,7") == [1000, 1001, 1002, 7]
