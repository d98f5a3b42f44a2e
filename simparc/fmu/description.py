"""An FMU's model description, read with FMPy: its interfaces, variables (array elements by
name), continuous states, units and platform binaries.

Every problem is ``ValueError((key,), message)``, the key relative to the ``plant`` section
(``fmu`` for the file itself), which ``config.check_plant`` reports as a located error.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "FMPY_MISSING",
    "INTERFACES",
    "REAL_TYPES",
    "Description",
    "Element",
    "fmpy_module",
    "read_description",
]

#: the one line a missing FMPy gives
FMPY_MISSING = "FMU plants need FMPy, which is not installed: pip install simparc[fmu]"
#: the interface names of ``plant.interface``
INTERFACES = ("co-simulation", "model-exchange")
#: the variable types simparc reads and drives (FMI 2.0 Real, FMI 3.0 Float64)
REAL_TYPES = frozenset({"Real", "Float64"})

_ELEMENT = re.compile(r"^(?P<name>.+?)\[(?P<index>\s*\d+\s*(?:,\s*\d+\s*)*)\]$")


def fmpy_module() -> Any:
    """The ``fmpy`` module (``ValueError`` saying how to install it when it is missing)."""
    try:
        import fmpy
    except ImportError:
        raise ValueError(("fmu",), FMPY_MISSING) from None
    return fmpy


@dataclass(frozen=True)
class Element:
    """One scalar of an FMU variable: ``name`` is the variable's name, with ``[i]`` (1-based, row
    major ``[i,j]`` for a matrix) for an element of an array; ``index`` its position in the
    variable's flat value."""

    var: Any  # fmpy.model_description.ModelVariable
    index: int
    name: str


class Description:
    """The model description of the FMU at ``path`` (``md``: FMPy's ``ModelDescription``)."""

    def __init__(self, path: Path, md: Any, members: list[str]):
        self.path = path
        self.md = md
        self.members = members
        self.version = 3 if md.fmiVersion.startswith("3") else 2
        self.variables: dict[str, Any] = {}
        for v in md.modelVariables:
            self.variables.setdefault(v.name, v)
        self.by_vr: dict[int, Any] = {}
        for v in md.modelVariables:
            if getattr(v, "alias", None) is None:  # an FMI 3.0 alias shares its variable's value reference
                self.by_vr.setdefault(v.valueReference, v)
        self._units = {u.name: u for u in md.unitDefinitions}

    @property
    def file(self) -> str:
        """The FMU's file name (how errors name it)."""
        return self.path.name

    # ------------------------------------------------------------------ interfaces

    def interfaces(self) -> list[str]:
        """The interfaces the FMU has, in ``INTERFACES`` order."""
        out = []
        if self.md.coSimulation is not None:
            out.append("co-simulation")
        if self.md.modelExchange is not None:
            out.append("model-exchange")
        return out

    def interface_type(self, interface: str) -> Any:
        """FMPy's ``CoSimulation`` or ``ModelExchange`` of ``interface``."""
        return self.md.coSimulation if interface == "co-simulation" else self.md.modelExchange

    def binary_path(self, interface: str) -> str:
        """The path in the archive of ``interface``'s binary for this platform."""
        fmpy = fmpy_module()
        ident = self.interface_type(interface).modelIdentifier
        folder = fmpy.platform_tuple if self.version == 3 else fmpy.platform
        return f"binaries/{folder}/{ident}{fmpy.sharedLibraryExtension}"

    def check_binary(self, interface: str) -> None:
        """The FMU must have a binary of ``interface``'s model for this platform (else a located
        error listing the platforms it has)."""
        want = self.binary_path(interface)
        if want in self.members:
            return
        have = sorted({m.split("/")[1] for m in self.members if m.startswith("binaries/") and m.count("/") >= 2 and not m.endswith("/")})
        sources = any(m.startswith("sources/") and m.endswith((".c", ".cpp")) for m in self.members)
        listed = ", ".join(have) if have else "none"
        hint = "; it ships C sources: compile them for this platform" if sources else ""
        raise ValueError(
            ("fmu",),
            f"{self.file} has no binary for this platform ({want} is missing); the platforms it has binaries for: {listed}{hint}",
        )

    # ------------------------------------------------------------------ variables

    def shape(self, var: Any, sizes: Mapping[int, int]) -> tuple[int, ...]:
        """The shape of ``var`` (``()`` for a scalar); ``sizes`` overrides structural parameters
        (value reference -> value)."""
        dims = []
        for d in var.dimensions:
            if d.start is not None:
                dims.append(int(d.start))
            else:
                vr = d.valueReference
                dims.append(int(sizes[vr]) if vr in sizes else int(self.by_vr[vr].start))
        return tuple(dims)

    def size(self, var: Any, sizes: Mapping[int, int]) -> int:
        """The number of scalars of ``var``."""
        n = 1
        for d in self.shape(var, sizes):
            n *= d
        return n

    def elements(self, var: Any, sizes: Mapping[int, int]) -> list[Element]:
        """The scalars of ``var`` in its flat (row-major) order, named ``x[1]``, ``A[1,2]``."""
        shape = self.shape(var, sizes)
        if not shape:
            return [Element(var, 0, var.name)]
        out = []
        n = self.size(var, sizes)
        for flat in range(n):
            idx, rest = [], flat
            for d in reversed(shape):
                idx.append(rest % d + 1)
                rest //= d
            out.append(Element(var, flat, f"{var.name}[{','.join(str(i) for i in reversed(idx))}]"))
        return out

    def lookup(self, name: str, sizes: Mapping[int, int]) -> list[Element]:
        """The scalars ``name`` denotes: a variable (all its elements) or one element ``x[2]``
        (``KeyError`` with a message if there is none)."""
        var = self.variables.get(name)
        if var is not None:
            return self.elements(var, sizes)
        m = _ELEMENT.match(name)
        if m is not None and m.group("name") in self.variables:
            var = self.variables[m.group("name")]
            shape = self.shape(var, sizes)
            idx = [int(i) for i in m.group("index").split(",")]
            if not shape:
                raise KeyError(f"{var.name!r} is a scalar, not an array")
            if len(idx) != len(shape) or any(not 1 <= i <= d for i, d in zip(idx, shape)):
                dims = " x ".join(str(d) for d in shape)
                raise KeyError(f"{name!r} is outside {var.name!r} ({dims}; indices start at 1)")
            flat = 0
            for i, d in zip(idx, shape):
                flat = flat * d + (i - 1)
            return [self.elements(var, sizes)[flat]]
        from difflib import get_close_matches

        close = get_close_matches(name, list(self.variables), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise KeyError(f"the FMU has no variable {name!r}{hint}")

    def states(self, sizes: Mapping[int, int]) -> list[tuple[Element, Element]]:
        """The continuous states in the order of the state vector, each with its derivative."""
        out = []
        for unknown in self.md.derivatives:
            der = unknown.variable
            state = der.derivative
            if state is None or not hasattr(state, "name"):
                continue
            out.extend(zip(self.elements(state, sizes), self.elements(der, sizes)))
        return out

    # ------------------------------------------------------------------ units

    def unit(self, var: Any) -> str | None:
        """The unit ``var`` declares (its own or its declared type's), or None."""
        if var.unit:
            return var.unit
        dt = var.declaredType
        return dt.unit if dt is not None and dt.unit else None

    def unit_definition(self, name: str) -> Any:
        """The ``UnitDefinitions`` entry named ``name`` (FMPy's ``Unit``), or None."""
        return self._units.get(name)


def read_description(path: str | Path) -> Description:
    """Open the FMU at ``path`` and read its model description (``ValueError((\"fmu\",), ...)``
    for a missing, corrupt or unsupported file, or a missing FMPy)."""
    fmpy_module()
    from fmpy.model_description import read_model_description

    p = Path(path)
    if not p.exists():
        raise ValueError(("fmu",), f"no such file: {p}")
    if not p.is_file():
        raise ValueError(("fmu",), f"{p} is not a file (an FMU is a .fmu zip archive)")
    try:
        with zipfile.ZipFile(p) as zf:
            members = zf.namelist()
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(("fmu",), f"{p.name} is not an FMU (not a zip archive: {exc})") from None
    if "modelDescription.xml" not in members:
        raise ValueError(("fmu",), f"{p.name} is not an FMU (it has no modelDescription.xml)")
    try:
        md = read_model_description(str(p), validate=True)
    except Exception as exc:  # FMPy raises plain Exceptions, lxml errors and its ValidationError
        problems = getattr(exc, "problems", None)
        text = problems[0] if problems else str(exc)
        text = " ".join(str(text).split())
        raise ValueError(("fmu",), f"{p.name}: invalid modelDescription.xml: {text}") from None
    if md.fmiVersion not in ("2.0",) and not md.fmiVersion.startswith("3."):
        raise ValueError(("fmu",), f"{p.name} is an FMI {md.fmiVersion} FMU; simparc imports FMI 2.0 and 3.0")
    if md.coSimulation is None and md.modelExchange is None:
        raise ValueError(("fmu",), f"{p.name} has neither a co-simulation nor a model exchange interface")
    return Description(p, md, members)
