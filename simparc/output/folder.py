"""Output folders that simparc owns, and only those.

Every folder simparc writes (a run's outputs, a study's) carries a marker file, ``.simparc-run``,
holding the simparc version, the kind of folder (``run`` or ``study``), the command that made it
and, for a run, the files it wrote. A folder is replaced (a run) or written into (a study) only
when it does not exist, is empty, or carries the marker of the same kind and, for a run, holds
nothing but the files simparc wrote there; any other folder is refused (``OutputFolderError``,
exit status 2) unless ``force`` is given. Even with ``force`` a folder that holds the current
directory or one of the inputs (the architecture file, the code it loads) is refused: replacing
it would delete them.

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
import signal
import sys
import tempfile
import threading
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..errors import SimparcError

__all__ = ["MARKER", "OutputFolderError", "atomic_folder", "check_target", "ensure_folder", "process_alive", "write_marker"]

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


def read_marker(path: Path) -> dict[str, Any] | None:
    """The marker of the folder ``path`` (``None``: none, or unreadable)."""
    try:
        doc = json.loads((Path(path) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if not p.is_dir() and p.name != MARKER)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (another user's counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale(parent: Path) -> list[Path]:
    """Remove the temporary folders simparc left under ``parent`` (for any output name) when its
    process died: ``.NAME.tmp-PID-*`` and ``.NAME.old-PID`` folders whose process is gone and
    that hold simparc's marker (or nothing)."""
    removed = []
    for p in Path(parent).glob(".*.tmp-*-*"):
        m = re.fullmatch(r"\..+\.tmp-(\d+)-[^-]*", p.name)
        ours = m is not None and p.is_dir() and not p.is_symlink() and (is_simparc_folder(p) or not any(p.iterdir()))
        if ours and int(m.group(1)) != os.getpid() and not process_alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    for p in Path(parent).glob(".*.old-*"):
        m = re.fullmatch(r"\..+\.old-(\d+)", p.name)
        if m and p.is_dir() and not p.is_symlink() and not process_alive(int(m.group(1))) and is_simparc_folder(p):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _contains(folder: Path, path: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


#: what a temporary folder's name adds to the target's (``.NAME.tmp-PID-XXXXXXXX``)
_TMP_EXTRA = len(".") + len(".tmp-4194304-") + 8


def _check_writable(target: Path) -> None:
    """Raise ``OutputFolderError`` when ``target`` (and its temporary folder beside it) could
    not be written: a name too long for the file system, a parent that is a file, or a parent
    (its nearest existing folder) that this user may not write into."""
    name_max = 255
    ancestor = target.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor.is_dir():
        try:
            name_max = os.pathconf(ancestor, "PC_NAME_MAX")
        except (OSError, ValueError, AttributeError):
            pass
    for part in target.parts:
        if len(os.fsencode(part)) > name_max:
            raise OutputFolderError(
                f"output folder {target}: a name in it is longer than the file system allows ({name_max} bytes); choose another -o"
            )
    if len(os.fsencode(target.name)) + _TMP_EXTRA > name_max:
        raise OutputFolderError(
            f"output folder {target}: its name is too long to write beside it ({name_max - _TMP_EXTRA} bytes at most); choose another -o"
        )
    if not ancestor.is_dir():
        raise OutputFolderError(f"output folder {target}: {ancestor} is not a folder; choose another -o")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputFolderError(
            f"output folder {target}: {ancestor} cannot be written (no permission, or a read-only file system); choose another -o"
        )


def check_target(target: Path, force: bool = False, inputs: Iterable[Path] = (), kind: str = "run") -> None:
    """Raise ``OutputFolderError`` unless simparc may write a folder of ``kind`` at ``target``;
    touches nothing.

    Allowed: a path that does not exist, an empty folder, a folder with simparc's marker of the
    same kind (for a run: holding only the files simparc wrote), or (with ``force``) any other
    folder that holds neither the current directory nor an input.
    """
    target = Path(target)
    verb = "replace it" if kind == "run" else "write into it"
    _check_writable(target)
    if target.is_symlink():
        raise OutputFolderError(f"output folder {target}: is a symbolic link; give the folder it points to")
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputFolderError(f"output folder {target}: exists and is not a folder; choose another -o")
    if _contains(target, Path.cwd()):
        raise OutputFolderError(f"output folder {target}: holds the current directory; choose another -o")
    for p in inputs:
        if _contains(target, Path(p)):
            raise OutputFolderError(f"output folder {target}: holds an input, {p}; choose another -o")
    if force or not any(target.iterdir()):
        return
    marker = read_marker(target)
    if marker is None:
        why = f"its {MARKER} is empty or unreadable" if (target / MARKER).exists() else f"no {MARKER} in it"
        raise OutputFolderError(
            f"output folder {target}: exists and was not made by simparc ({why}); choose another -o, or pass --force to {verb}"
        )
    if marker.get("kind", "run") != kind:
        raise OutputFolderError(
            f"output folder {target}: holds simparc's {marker.get('kind')} outputs, not a {kind}'s; choose another -o, or pass --force to {verb}"
        )
    if kind == "run" and isinstance(marker.get("files"), list):
        extra = sorted(set(_files_under(target)) - set(marker["files"]))
        if extra:
            shown = ", ".join(extra[:3]) + (f" and {len(extra) - 3} more" if len(extra) > 3 else "")
            raise OutputFolderError(
                f"output folder {target}: holds files simparc did not write ({shown}); move them, choose another -o, or pass --force to {verb}"
            )


def write_marker(folder: Path, kind: str, files: Sequence[str] | None = None) -> None:
    """Write simparc's marker into ``folder`` (version, kind of folder, command, time and, when
    given, the files simparc wrote there)."""
    doc: dict[str, Any] = {
        "simparc": _version(),
        "kind": kind,
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else [],
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if files is not None:
        doc["files"] = list(files)
    (Path(folder) / MARKER).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def ensure_folder(target: Path, kind: str, force: bool = False, inputs: Iterable[Path] = ()) -> Path:
    """Create (or reuse) a folder that simparc writes into incrementally, such as a study's.

    Checked by ``check_target``; the marker is written when it is missing. Nothing is deleted.
    """
    target = Path(target)
    check_target(target, force, inputs, kind)
    target.mkdir(parents=True, exist_ok=True)
    if not is_simparc_folder(target):
        write_marker(target, kind)
    return target


_HELD = ("SIGINT", "SIGTERM")


def _hold_signals() -> Any:
    """Block Ctrl-C and SIGTERM in this thread (they stay pending); the previous mask, or
    ``None`` where signals cannot be blocked (another thread, another platform)."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        return None
    return signal.pthread_sigmask(signal.SIG_BLOCK, {getattr(signal, s) for s in _HELD})


def _signal_pending() -> bool:
    """Whether a held Ctrl-C or SIGTERM waits to be delivered."""
    if not hasattr(signal, "sigpending"):
        return False
    return bool(signal.sigpending() & {getattr(signal, s) for s in _HELD})


def _release_signals(mask: Any) -> None:
    """Restore the mask ``_hold_signals`` returned (a pending signal is delivered now)."""
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextmanager
def atomic_folder(target: Path, kind: str = "run", force: bool = False, inputs: Iterable[Path] = ()) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; on success it becomes ``target``.

    ``target`` is checked first (``check_target``): a folder that is not simparc's is refused
    before anything is created. The marker is written into the new folder.
    """
    target = Path(target)
    inputs = list(inputs)
    check_target(target, force, inputs, kind)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target.parent)
    # Ctrl-C and SIGTERM are held while the temporary folder is made, removed or renamed into
    # place: a signal then arrives between these steps, never in the middle of one (which could
    # leave a half-removed folder behind)
    mask = _hold_signals()
    tmp: Path | None = None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-{os.getpid()}-", dir=target.parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # an ordinary folder once in place, not mkdtemp's 0700
        _release_signals(mask)  # a signal that came meanwhile is raised here, inside the try
        write_marker(tmp, kind)
        yield tmp
        write_marker(tmp, kind, _files_under(tmp))
        check_target(target, force, inputs, kind)  # the target may have changed while we wrote
        _hold_signals()
        if _signal_pending():  # stopped while writing: nothing is put in place
            raise KeyboardInterrupt
        old = None
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            target.rename(old)
        tmp.rename(target)
        tmp = None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        _hold_signals()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        _release_signals(mask)
