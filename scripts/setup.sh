#!/usr/bin/env bash
# Create .venv (Python >= 3.12) with the plugin installed in editable mode, offline-safe.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3.12 python3; do
    if command -v "$cand" >/dev/null && "$cand" -c 'import sys; sys.exit(sys.version_info < (3, 12))'; then
      PY=$cand; break
    fi
  done
fi
[ -n "$PY" ] || { echo "error: Python >= 3.12 is required (lerobot 0.6)" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test]"
# torchcodec needs a system FFmpeg, which these machines lack: every process would print a long
# traceback before lerobot falls back to PyAV. Image-stored datasets never decode video.
.venv/bin/python -m pip uninstall --quiet -y torchcodec 2>/dev/null || true
.venv/bin/python -c "import lerobot, lerobot_swinplus, ale_py; print('lerobot', lerobot.__version__ if hasattr(lerobot, '__version__') else '?', '- setup ok')"
