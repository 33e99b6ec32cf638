"""Build a folder next to its destination and move it into place only when complete.

A reader of `out` sees either nothing (or the previous version, with overwrite) or the finished
folder, never a half-written one: the build happens in a hidden temporary folder on the same
filesystem, and `os.rename` of a folder is atomic there. If the process is killed outright, the
hidden `.<name>.partial-*` folder is all that remains; the next build of the same `out` removes
such leftovers.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from dataset_tools.agc_errors import AgcInputError


def _partial_prefix(out: Path) -> str:
    return f".{out.name}.partial-"


def check_destination(out: Path, overwrite: bool) -> None:
    """Refuse an existing `out` unless `overwrite`, before any work is done."""
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise AgcInputError("output exists; pass --overwrite to replace it", out)


def _remove_stale(out: Path) -> None:
    """Remove `.<name>.partial-<pid>-*` leftovers of builds whose process no longer runs."""
    prefix = _partial_prefix(out)
    for p in out.parent.glob(prefix + "*"):
        pid = p.name[len(prefix) :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def atomic_dir(out: Path | str, overwrite: bool = False) -> Iterator[tuple[Path, Path]]:
    """Yield `(build, scratch)`: `build` (not yet existing) becomes `out` when the block succeeds.

    `scratch` is an existing folder for temporary files, deleted with everything else at the end.
    On any exception (KeyboardInterrupt included) nothing is moved and `out` is left as it was.

    Raises:
        AgcInputError: `out` exists and not `overwrite`.
    """
    out = Path(out).absolute()
    check_destination(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(out)
    tmp = Path(tempfile.mkdtemp(prefix=f"{_partial_prefix(out)}{os.getpid()}-", dir=out.parent))
    try:
        scratch = tmp / "scratch"
        scratch.mkdir()
        yield tmp / out.name, scratch
        build = tmp / out.name
        if not build.is_dir():
            raise RuntimeError(f"nothing was built at {build}")
        # Check again: another process may have created `out` meanwhile.
        check_destination(out, overwrite)
        if out.exists() or out.is_symlink():
            old = tmp / "previous"
            os.rename(out, old)  # moved aside within the same folder: atomic, and undone on failure
            try:
                os.rename(build, out)
            except BaseException:
                os.rename(old, out)
                raise
        else:
            os.rename(build, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
