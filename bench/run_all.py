"""Run the benchmarks and write their output into docs/performance.md.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/run_all.py [--only train inference ...]

Each benchmark's printed figures replace the block between `<!-- bench:NAME -->` and
`<!-- /bench:NAME -->` in docs/performance.md, headed by the exact command, the date, the machine
and the library versions. The text around the blocks (what the figures mean) is written by hand.
A block carries no heading of its own (a bench titles its tables with plain lines), so it sits inside
the hand-written section that reads it.
Run on an otherwise idle machine: the scripts time things side by side, but absolute figures
still move with other load.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "performance.md"
BENCHES = {
    "compile_step": ["bench/bench_compile_step.py", "--batch", "16", "--variants", "e", "c", "eb", "cb"],
    "train": ["bench/bench_train.py"],
    "inference": ["bench/bench_inference.py"],
    "compile_inference": ["bench/probe_compile_inference.py"],
    "loader": ["bench/bench_loader.py", "--dataset.root", "runs/main/data/round0"],
    "lerobot_train": [
        "bench/bench_lerobot_train.py",
        "--dataset.root",
        "runs/main/data/round0",
        "--paper-epoch",
    ],
    "profile": ["bench/profile_swinplus.py"],
    "step_options": ["bench/bench_step_options.py"],
    "train_paths": [
        "bench/bench_train_paths.py",
        "--dataset.root",
        "runs/main/data/round0",
        "--rounds",
        "1",
        "--paths",
        "old,reads,new,new_b64",
    ],
    "eval_paths": [
        "bench/bench_eval_paths.py",
        "--policy.path",
        "runs/main/train/round0/checkpoints/last/pretrained_model",
        "--paths",
        "old,aten_softmax,new",
    ],
    "eval_profile": [
        "bench/profile_eval.py",
        "--policy.path",
        "runs/main/train/round0/checkpoints/last/pretrained_model",
        "--ops-steps",
        "100",
    ],
    "attention": ["bench/probe_attention.py"],
    "convert": ["bench/bench_convert.py", "--frames", "6000", "--episodes", "2"],
}
# Benches whose output is not Markdown (profiler tables, aligned columns): kept as printed, fenced.
FENCED = ("profile", "convert")


def versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    def installed(name: str) -> str:
        try:
            return f"{name} {version(name)}"
        except PackageNotFoundError:  # timm comes with the `bench` extra, which only bench_train needs
            return f"{name} not installed"

    libs = ", ".join(installed(n) for n in ("torch", "lerobot", "timm", "opencv-python-headless"))
    cpu = platform.processor() or platform.machine()
    model = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        m = re.search(r"model name\s*:\s*(.+)", cpuinfo.read_text())
        model = m.group(1).strip() if m else ""
    return f"{model or cpu}, {os.cpu_count()} cores; Python {platform.python_version()}; {libs}"


def replace_block(text: str, name: str, body: str) -> str:
    start, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    block = f"{start}\n{body.rstrip()}\n{end}"
    if start in text:
        return re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: block, text, flags=re.S)
    return text.rstrip() + "\n\n" + block + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", nargs="+", choices=sorted(BENCHES), default=list(BENCHES))
    args = parser.parse_args()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    for name in args.only:
        cmd = [sys.executable, *BENCHES[name]]
        shown = " ".join(["HF_HUB_OFFLINE=1 .venv/bin/python", *BENCHES[name]])
        print(f"$ {shown}", flush=True)
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if proc.returncode:
            raise SystemExit(f"{name} failed:\n{proc.stderr[-3000:]}")
        out = proc.stdout
        print(out, flush=True)
        stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
        figures = f"```\n{out.strip()}\n```" if name in FENCED else out.strip()
        body = f"Command: `{shown}` ({stamp}). Machine: {versions()}.\n\n{figures}"
        DOC.write_text(replace_block(DOC.read_text(), name, body))


if __name__ == "__main__":
    main()
