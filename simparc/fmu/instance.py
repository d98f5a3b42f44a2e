"""One FMU instance through FMPy: the same calls for FMI 2.0 and 3.0, model exchange and
co-simulation, and every failure as an ``FMIFailure`` naming the FMI function, the status it
returned and the FMU's last log message.

The FMU is extracted once per process and file version into a temporary folder removed at
exit (``simparc-fmu-PID-*``: one left by a killed process is removed by the next extraction).
A truncated ELF binary is refused before it is loaded (loading one ends the process with
SIGBUS, beyond any error handling). The instance logs into a small buffer (library code never
prints); it is terminated and freed by ``close`` or, at the latest, when it is garbage-collected.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re
import shutil
import struct
import tempfile
import weakref
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..output.folder import process_alive
from .description import Description

__all__ = ["STATUS", "FMIFailure", "Instance", "extracted"]

#: FMI status codes by value (fmi2Status, fmi3Status)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

_EXTRACTED: dict[tuple[str, int, int], str] = {}


def _remove_extracted() -> None:
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)
    _EXTRACTED.clear()


atexit.register(_remove_extracted)


def _remove_stale() -> None:
    """Remove the extraction folders of simparc processes that died (killed: no ``atexit``)."""
    for p in Path(tempfile.gettempdir()).glob("simparc-fmu-*-*"):
        m = re.fullmatch(r"simparc-fmu-(\d+)-[^-/]*", p.name)
        try:
            mine = p.is_dir() and not p.is_symlink() and p.stat().st_uid == os.getuid()
        except OSError:
            continue
        if m and mine and int(m.group(1)) != os.getpid() and not process_alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)


def extracted(path: Path) -> str:
    """The folder ``path`` is extracted to (once per process and file version)."""
    from fmpy import extract

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    folder = _EXTRACTED.get(key)
    if folder is None or not Path(folder).is_dir():
        if not _EXTRACTED:
            _remove_stale()
        folder = tempfile.mkdtemp(prefix=f"simparc-fmu-{os.getpid()}-")
        try:
            extract(str(path), folder)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        _EXTRACTED[key] = folder
    return folder


def elf_shortfall(path: str | Path) -> tuple[int, int] | None:
    """``(size, needed)`` when ``path`` is an ELF file shorter than its own headers say (its
    program segments, its section table): a truncated copy. ``None`` when it is whole, or not
    ELF (other formats are left to the loader)."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
            size = os.fstat(f.fileno()).st_size
            if head[:4] != b"\x7fELF" or len(head) < 52:
                return None
            wide, order = head[4] == 2, "<" if head[5] == 1 else ">"
            if wide:
                phoff, shoff = struct.unpack_from(order + "QQ", head, 32)
                phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", head, 54)
            else:
                phoff, shoff = struct.unpack_from(order + "II", head, 28)
                phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", head, 42)
            needed = max(phoff + phnum * phentsize, shoff + shnum * shentsize if shoff else 0)
            if needed <= size:
                f.seek(phoff)
                table = f.read(phnum * phentsize)
                for i in range(phnum if len(table) == phnum * phentsize else 0):
                    if wide:
                        offset, filesz = struct.unpack_from(order + "Q16xQ", table, i * phentsize + 8)
                    else:
                        offset, filesz = struct.unpack_from(order + "I8xI", table, i * phentsize + 4)
                    needed = max(needed, offset + filesz)
    except (OSError, struct.error):
        return None
    return (size, needed) if needed > size else None


class FMIFailure(Exception):
    """An FMI call failed: ``function`` returned ``status`` (``Discard``, ``Error``, ``Fatal``;
    ``NULL`` for a failed instantiation), ``log`` the FMU's last message about it."""

    def __init__(self, function: str, status: str, log: str = ""):
        self.function = function
        self.status = status
        self.log = log
        super().__init__(self.text())

    def text(self, where: str = "") -> str:
        """``fmi2DoStep<where> returned Error ("the FMU's message")``."""
        said = f' ("{self.log}")' if self.log else ""
        return f"{self.function}{where} returned {self.status}{said}"


def _text(b: Any) -> str:
    if b is None:
        return ""
    s = b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)
    return " ".join(s.split())[:300]


def _release(fmu: Any, state: dict[str, Any]) -> None:
    """Terminate (when it still may be) and free an FMU instance, once."""
    if state.get("freed") or fmu.component is None:
        return
    state["freed"] = True
    try:
        if state.get("initialized") and not state.get("failed"):
            fmu.terminate()
    except Exception:  # an FMU failing to terminate is still freed
        pass
    if state.get("fatal"):  # after Fatal the FMI standard allows no call at all
        return
    try:
        fmu.freeInstance()
    except Exception:
        pass


class Instance:
    """One instance of the FMU ``desc`` for ``interface`` (``co-simulation`` or
    ``model-exchange``), instantiated and not yet initialized."""

    def __init__(self, desc: Description, interface: str, name: str):
        from fmpy import fmi2, fmi3

        self.desc = desc
        self.cs = interface == "co-simulation"
        self.v3 = desc.version == 3
        self.log: deque[tuple[int, str]] = deque(maxlen=8)
        log = self.log
        folder = extracted(desc.path)
        args = {
            "guid": desc.md.guid,
            "modelIdentifier": desc.interface_type(interface).modelIdentifier,
            "unzipDirectory": folder,
            "instanceName": name,
        }
        self.state: dict[str, Any] = {}
        binary = desc.binary_path(interface)
        short = elf_shortfall(Path(folder) / binary)
        if short is not None:
            raise FMIFailure("loading the binary", "an error", f"{binary} is truncated ({short[0]:,} bytes; its headers need {short[1]:,})")
        try:
            if self.v3:
                self.fmu = (fmi3.FMU3Slave if self.cs else fmi3.FMU3Model)(**args)
            else:
                self.fmu = (fmi2.FMU2Slave if self.cs else fmi2.FMU2Model)(**args)
        except Exception as exc:  # a library that does not load or lacks an FMI function
            raise FMIFailure("loading the binary", "an error", _text(str(exc))) from None
        if self.v3:

            def log3(env: Any, status: int, category: Any, message: Any) -> None:
                log.append((int(status), _text(message)))

            self._logger = log3
        else:

            def log2(env: Any, instance: Any, status: int, category: Any, message: Any) -> None:
                log.append((int(status), _text(message)))

            callbacks = fmi2.fmi2CallbackFunctions()
            callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(log2)
            callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
            callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
            self._callbacks = callbacks
        fn = "fmi3Instantiate" + ("CoSimulation" if self.cs else "ModelExchange") if self.v3 else "fmi2Instantiate"
        try:
            if self.v3 and self.cs:
                self.fmu.instantiate(logMessage=self._logger, eventModeUsed=False, earlyReturnAllowed=False)
            elif self.v3:
                self.fmu.instantiate(logMessage=self._logger)
            else:
                self.fmu.instantiate(callbacks=self._callbacks)
        except Exception:
            self.fmu.component = None
            try:
                self.fmu.freeLibrary()
            except Exception:
                pass
            raise FMIFailure(fn, "NULL", self.last_log()) from None
        self.c = self.fmu.component
        self._finalizer = weakref.finalize(self, _release, self.fmu, self.state)

    # ------------------------------------------------------------------ errors

    def last_log(self) -> str:
        """The FMU's last message of a status above OK (else its last message at all)."""
        for status, text in reversed(self.log):
            if status > 0 and text:
                return text
        return self.log[-1][1] if self.log else ""

    def failure(self, exc: Exception, function: str | None = None) -> FMIFailure:
        """``exc`` (raised by an FMPy call) as an ``FMIFailure``; the instance is marked failed."""
        from fmpy.fmi1 import FMICallException

        self.state["failed"] = True
        if isinstance(exc, FMICallException):
            status = STATUS[exc.status] if 0 <= exc.status < len(STATUS) else f"status {exc.status}"
            if exc.status == 4:
                self.state["fatal"] = True
            return FMIFailure(exc.function, status, self.last_log())
        return FMIFailure(function or "an FMI call", "an error", self.last_log() or _text(f"{type(exc).__name__}: {exc}"))

    # ------------------------------------------------------------------ setup

    def set_values(self, var: Any, values: Sequence[Any]) -> None:
        """Set ``var`` to ``values`` (all its scalars) with the setter of its type."""
        t = var.type
        if self.v3:
            setter = {"Enumeration": "setInt64"}.get(t, f"set{t}")
        else:
            setter = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger", "Boolean": "setBoolean"}.get(t, "setString")
        try:
            getattr(self.fmu, setter)([var.valueReference], list(values))
        except Exception as exc:
            raise self.failure(exc, setter) from None

    def configure(self, settings: Sequence[tuple[Any, Sequence[Any]]]) -> None:
        """Set structural parameters (FMI 3.0) in configuration mode."""
        try:
            self.fmu.enterConfigurationMode()
            for var, values in settings:
                self.set_values(var, values)
            self.fmu.exitConfigurationMode()
        except FMIFailure:
            raise
        except Exception as exc:
            raise self.failure(exc, "fmi3EnterConfigurationMode") from None

    def initialize(self) -> float | None:
        """Initialize at t = 0 and enter step mode (co-simulation) or continuous-time mode
        (model exchange, after the event iteration); the next time event of a model exchange
        FMU, if it schedules one."""
        fmu = self.fmu
        nxt: float | None = None
        try:
            if self.v3:
                fmu.enterInitializationMode(startTime=0.0)
                fmu.exitInitializationMode()
            else:
                fmu.setupExperiment(startTime=0.0)
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
            self.state["initialized"] = True
            if not self.cs:
                for _ in range(1000):
                    if self.v3:
                        needed, terminate, _, _, defined, when = fmu.updateDiscreteStates()
                    else:
                        needed, terminate, _, _, defined, when = fmu.newDiscreteStates()
                    if terminate:
                        raise FMIFailure("the event iteration at t = 0", "terminateSimulation", self.last_log())
                    if not needed:
                        break
                nxt = when if defined else None
                fmu.enterContinuousTimeMode()
        except FMIFailure:
            self.state["failed"] = True
            raise
        except Exception as exc:
            raise self.failure(exc, "the initialization") from None
        return nxt

    def close(self) -> None:
        """Terminate and free the instance (at most once)."""
        self._finalizer()


def real_array(n: int) -> Any:
    """A C array of ``n`` doubles."""
    return (ctypes.c_double * max(1, n))()


def vr_array(vrs: Sequence[int]) -> Any:
    """A C array of value references."""
    return (ctypes.c_uint * max(1, len(vrs)))(*vrs)
