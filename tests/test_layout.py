"""The package layout holds: imports between the parts run one way, and no module hides an import of
our own code inside a function (a sign of a cycle dodged rather than removed).

The parts, each importing only the parts before it:

    dataset_tools  <-  lerobot_swinplus.policy  <-  lerobot_swinplus.game  <-  lerobot_swinplus.jobs

`lerobot_swinplus/__init__.py` (the plugin's registration: policy, env, the dataset reads) and
`lerobot_swinplus.data` (patches of lerobot's dataset reader, which import lerobot only) sit outside
the chain.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("dataset_tools", "lerobot_swinplus.policy", "lerobot_swinplus.game", "lerobot_swinplus.jobs")
OURS = ("dataset_tools", "lerobot_swinplus")
MAX_LINES = 400
# Imports deferred into a function on purpose, with the reason. The cycle check below counts them like
# any other import, so none of them can hide a cycle.
DEFERRED = {
    ("dataset_tools.agc_to_lerobot", "dataset_tools.agc_pipeline"): "imports lerobot (seconds): the "
    "argument errors of agc-to-lerobot come first",
}


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of our two packages."""
    found = {}
    for package in OURS:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def resolve(module: str, path: Path, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The absolute names `node` imports (relative imports resolved against `module`)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level == 0:
        base = node.module or ""
    else:
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        package = package[: len(package) - (node.level - 1)]
        base = ".".join(package + ([node.module] if node.module else []))
    # `from .game import expert` imports the module `game.expert`, `from .x import name` only `x`.
    return [base] + [f"{base}.{a.name}" for a in node.names]


def part_of(name: str) -> int | None:
    for i, part in enumerate(PARTS):
        if name == part or name.startswith(part + "."):
            return i
    return None


def imports(module: str, path: Path) -> list[tuple[ast.AST, str, bool]]:
    """(node, imported name, at module level) for each import of our packages in `path`."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            for name in resolve(module, path, node):
                if name.split(".")[0] in OURS:
                    out.append((node, name, id(node) in top))
    return out


def test_every_module_belongs_to_a_part() -> None:
    outside = [m for m in modules() if part_of(m) is None]
    assert sorted(outside) == [
        "lerobot_swinplus",
        "lerobot_swinplus.data",
        "lerobot_swinplus.data.cached_items",
        "lerobot_swinplus.data.column_reads",
        "lerobot_swinplus.data.screen_cache",
    ]


def test_the_reader_patches_import_none_of_the_parts() -> None:
    """`lerobot_swinplus.data` patches lerobot's reader: every part may use it, it uses none of them."""
    wrong = [
        f"{path.relative_to(ROOT)}:{node.lineno} imports {name}"
        for module, path in modules().items()
        if module.startswith("lerobot_swinplus.data")
        for node, name, _ in imports(module, path)
        if not name.startswith("lerobot_swinplus.data")
    ]
    assert not wrong, "\n".join(wrong)


def test_imports_run_one_way_between_the_parts() -> None:
    wrong = []
    for module, path in modules().items():
        own = part_of(module)
        if own is None:
            continue
        for node, name, _ in imports(module, path):
            other = part_of(name)
            if name == "lerobot_swinplus" or (other is not None and other > own):
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} ({PARTS[own]}) imports {name}")
    assert not wrong, "\n".join(wrong)


def test_no_import_of_our_code_inside_a_function() -> None:
    hidden = [
        f"{path.relative_to(ROOT)}:{node.lineno} imports {name}"
        for module, path in modules().items()
        for node, name, at_top in imports(module, path)
        if not at_top and (module, name.rsplit(".", 1)[0]) not in DEFERRED and (module, name) not in DEFERRED
    ]
    assert not hidden, "\n".join(hidden)


def test_no_cycle_between_modules() -> None:
    """Between modules too (within a part): a depth-first search over every import, deferred ones
    included."""
    mods = modules()
    graph = {m: sorted({n for _, n, _ in imports(m, p) if n in mods and n != m}) for m, p in mods.items()}
    # A package's `__init__` re-exporting its own modules is how Python packages work, not a cycle.
    graph = {m: [n for n in deps if not m.startswith(n + ".")] for m, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in graph[m]:
            if state.get(n) == 1:
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(n) :] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m)


def test_no_module_is_over_400_lines() -> None:
    long = {m: n for m, p in modules().items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_the_rule_sees_a_wrong_way_import(tmp_path: Path) -> None:
    """The checks above would catch the imports this layout removed (so they can fail)."""
    path = tmp_path / "agc_overlap.py"
    path.write_text("def f():\n    from lerobot_swinplus.game.recorder import existing_ids\n")
    (node, name, at_top), *_ = imports("dataset_tools.agc_overlap", path)
    assert name == "lerobot_swinplus.game.recorder" and not at_top
    assert part_of(name) > part_of("dataset_tools.agc_overlap")


def test_a_foreign_dataset_tools_package_is_named_not_used(tmp_path: Path) -> None:
    """`dataset_tools` is a generic name: if another distribution's package of that name comes first on
    the path, importing the plugin says so (naming the file) instead of failing on a missing module."""
    import subprocess
    import sys

    (tmp_path / "dataset_tools").mkdir()
    (tmp_path / "dataset_tools" / "__init__.py").write_text('"""Someone else\'s dataset tools."""\n')
    proc = subprocess.run(
        [sys.executable, "-c", "import lerobot_swinplus"],
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin", "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode != 0
    assert f"{tmp_path / 'dataset_tools' / '__init__.py'} is not lerobot-swinplus's" in proc.stderr
