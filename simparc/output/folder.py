"""Output folders that simparc owns, and only those.

Every folder simparc writes (a run's outputs, a study's) carries a marker file, ``.simparc-run``,
holding the simparc version, the kind of folder and the command that made it. A folder is
replaced (a run) or written into (a study) only when it does not exist, is empty, or carries the
marker; any other folder is the user's and is refused (``OutputFolderError``, exit status 2)
unless ``force`` is given. Even with ``force`` a folder that holds the current directory or one of
the input files is refused: replacing it would delete them.

A run's folder is written whole or not at all: ``atomic_folder`` yields a temporary folder beside
the target (``.NAME.tmp-PID-XXXX``) and renames it into place once everything is written. The
temporary folder is removed on every exit path Python sees (an error, Ctrl-C, SIGTERM through
the CLI's handler); one left by a process that was killed outright is removed by the next run
into the same parent folder, once its process is gone.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from ..errors import SimparcError

__all__ = ["MARKER", "OutputFolderError", "atomic_folder", "check_target", "ensure_folder", "write_marker"]

#: the file that marks a folder as made by simparc
MARKER = ".simparc-run"


class OutputFolderError(SimparcError):
    """An output folder that simparc will not replace (it is not simparc's, or it holds inputs)."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("simparc")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "unknown"


def is_simparc_folder(path: Path) -> bool:
    """True when ``path`` is a folder carrying simparc's marker."""
    return (Path(path) / MARKER).is_file()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove the temporary folders of ``name`` under ``parent`` left by dead processes."""
    removed = []
    for p in Path(parent).glob(f".{name}.tmp-*-*"):
        m = re.fullmatch(rf"\.{re.escape(name)}\.tmp-(\d+)-.*", p.name)
        if m and p.is_dir() and not p.is_symlink() and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    for p in Path(parent).glob(f".{name}.old-*"):
        m = re.fullmatch(rf"\.{re.escape(name)}\.old-(\d+)", p.name)
        if m and p.is_dir() and not p.is_symlink() and not _alive(int(m.group(1))) and is_simparc_folder(p):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _contains(folder: Path, path: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def check_target(target: Path, force: bool = False, inputs: Iterable[Path] = ()) -> None:
    """Raise ``OutputFolderError`` unless simparc may write ``target``; touches nothing.

    Allowed: a path that does not exist, an empty folder, a folder with simparc's marker, or
    (with ``force``) any other folder that holds neither the current directory nor an input.
    """
    target = Path(target)
    if not target.exists() and not target.is_symlink():
        return
    if target.is_symlink() or not target.is_dir():
        raise OutputFolderError(f"output folder {target}: exists and is not a folder; choose another -o")
    cwd = Path.cwd()
    if _contains(target, cwd):
        raise OutputFolderError(f"output folder {target}: holds the current directory; choose another -o")
    for p in inputs:
        if _contains(target, Path(p)):
            raise OutputFolderError(f"output folder {target}: holds the input file {p}; choose another -o")
    if is_simparc_folder(target) or force or not any(target.iterdir()):
        return
    raise OutputFolderError(
        f"output folder {target}: exists and was not made by simparc (no {MARKER} in it); choose another -o, or pass --force to replace it"
    )


def write_marker(folder: Path, kind: str) -> None:
    """Write simparc's marker into ``folder`` (version, kind of folder, command, time)."""
    doc = {
        "simparc": _version(),
        "kind": kind,
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else [],
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    (Path(folder) / MARKER).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def ensure_folder(target: Path, kind: str, force: bool = False, inputs: Iterable[Path] = ()) -> Path:
    """Create (or reuse) a folder that simparc writes into incrementally, such as a study's.

    Checked by ``check_target``; the marker is written when it is missing. Nothing is deleted.
    """
    target = Path(target)
    check_target(target, force, inputs)
    target.mkdir(parents=True, exist_ok=True)
    if not is_simparc_folder(target):
        write_marker(target, kind)
    return target


@contextmanager
def atomic_folder(target: Path, kind: str = "run", force: bool = False, inputs: Iterable[Path] = ()) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; on success it becomes ``target``.

    ``target`` is checked first (``check_target``): a folder that is not simparc's is refused
    before anything is created. The marker is written into the new folder.
    """
    target = Path(target)
    inputs = list(inputs)
    check_target(target, force, inputs)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target.parent, target.name)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-{os.getpid()}-", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # an ordinary folder once in place, not mkdtemp's 0700
    try:
        write_marker(tmp, kind)
        yield tmp
        check_target(target, force, inputs)  # the target may have appeared while we wrote
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        target.rename(old)
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
