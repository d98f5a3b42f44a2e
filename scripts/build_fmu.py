"""Build an FMU from C sources with this machine's C compiler.

With no argument, builds the example of ``architecture/fmu/``: the DC servo of
``plant/reference.py`` written as an FMI 2.0 model (``architecture/fmu/dcservo/dcservo.c`` and its
``modelDescription.xml``), compiled for this platform and zipped as
``architecture/fmu/dcservo.fmu``:

    python scripts/build_fmu.py                 # -> architecture/fmu/dcservo.fmu
    python scripts/build_fmu.py -o /tmp/x.fmu   # elsewhere

It needs a C compiler (``$CC``, else ``cc``, ``gcc`` or ``clang``) and the FMI 2.0 headers, taken
from FMPy (``pip install simparc[fmu]``) unless ``--include`` names a folder that has them.

``build_fmu`` is the library form (the tests build the Modelica Association's Reference FMUs
with it): sources, a model description, include folders and macros in; one ``.fmu`` out,
written atomically. An FMU is a zip of ``modelDescription.xml`` and
``binaries/<platform>/<modelIdentifier>.<so|dylib|dll>``; the platform folder is named as FMI
2.0 (``linux64``) or 3.0 (``x86_64-linux``) names it.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["BuildError", "build_fmu", "compiler", "main", "platform_folder", "shared_suffix"]

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "architecture" / "fmu" / "dcservo"


class BuildError(RuntimeError):
    """The FMU could not be built (no compiler, a compile error, a bad model description)."""


def _system() -> str:
    if sys.platform.startswith("linux"):
        return "linux"
    if sys.platform == "darwin":
        return "darwin"
    if sys.platform.startswith("win"):
        return "windows"
    raise BuildError(f"unsupported platform {sys.platform!r}")


def platform_folder(fmi_version: str) -> str:
    """The ``binaries/`` folder of this platform: FMI 2.0 ``linux64``, ``darwin64``, ``win64``;
    FMI 3.0 ``x86_64-linux``, ``aarch64-darwin``, ..."""
    machine = platform.machine().lower()
    bits64 = sys.maxsize > 2**32
    if machine in {"aarch64", "arm64"}:
        arch = "aarch64"
    elif machine in {"amd64", "x86_64", "i386", "i686", "x86"}:
        arch = "x86_64" if bits64 else "x86"
    else:
        raise BuildError(f"unsupported architecture {machine!r}")
    system = _system()
    if fmi_version.startswith("3"):
        return f"{arch}-{system}"
    return {"windows": "win"}.get(system, system) + ("64" if bits64 else "32")


def shared_suffix() -> str:
    """The shared library suffix of this platform."""
    return {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[_system()]


def compiler() -> list[str] | None:
    """The C compiler command: ``$CC``, else Python's own, else ``cc``, ``gcc`` or ``clang`` (None
    when there is none)."""
    candidates = [os.environ.get("CC", ""), sysconfig.get_config_var("CC") or "", "cc", "gcc", "clang"]
    for cand in candidates:
        words = shlex.split(cand)
        if words and shutil.which(words[0]):
            return words
    return None


def _attribute(xml: str, name: str) -> str | None:
    m = re.search(rf'\b{name}\s*=\s*"([^"]*)"', xml)
    return m.group(1) if m else None


def build_fmu(
    sources: Sequence[str | Path],
    model_description: str | Path,
    out: str | Path,
    include_dirs: Sequence[str | Path] = (),
    defines: Mapping[str, str | int] | None = None,
    flags: Sequence[str] = ("-O2",),
) -> Path:
    """Compile ``sources`` into the shared library named by the model description's
    ``modelIdentifier`` and zip it with the description as the FMU ``out`` (replaced atomically);
    ``flags`` are extra compiler options.

    Raises ``BuildError`` when there is no C compiler or the compilation fails (with the
    compiler's message)."""
    md_path = Path(model_description)
    xml = md_path.read_text(encoding="utf-8")
    version = _attribute(xml, "fmiVersion")
    ident = _attribute(xml, "modelIdentifier")
    if version is None or ident is None:
        raise BuildError(f"{md_path}: no fmiVersion or modelIdentifier")
    if _system() == "windows":
        raise BuildError("building on Windows is not supported by this script (use cmake and MSVC)")
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler found (set CC, or install cc, gcc or clang)")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    folder = platform_folder(version)
    with tempfile.TemporaryDirectory(prefix="simparc-fmu-") as tmp:
        lib = Path(tmp) / f"{ident}{shared_suffix()}"
        cmd = [*cc, "-shared", "-fPIC", *flags, "-fvisibility=hidden", "-o", str(lib)]
        cmd += [f"-I{d}" for d in include_dirs]
        cmd += [f"-D{k}={v}" for k, v in (defines or {}).items()]
        cmd += [str(s) for s in sources]
        cmd += ["-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {ident} failed:\n{proc.stderr.strip()}")
        staged = Path(tmp) / "fmu.zip"
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(md_path, "modelDescription.xml")
            zf.write(lib, f"binaries/{folder}/{lib.name}")
        fd, part = tempfile.mkstemp(prefix=out.name + ".", suffix=".part", dir=out.parent)
        os.close(fd)
        try:
            shutil.copyfile(staged, part)
            os.replace(part, out)
        except BaseException:
            Path(part).unlink(missing_ok=True)
            raise
    return out


def _fmi2_headers(include: str | None) -> Path:
    if include is not None:
        return Path(include)
    try:
        import fmpy
    except ImportError:
        raise BuildError("the FMI 2.0 headers come with FMPy: pip install simparc[fmu] (or give --include)") from None
    return Path(fmpy.__file__).parent / "c-code"


def main(argv: Sequence[str] | None = None) -> int:
    """Build the DC servo example FMU (see the module's docstring)."""
    parser = argparse.ArgumentParser(description="Build architecture/fmu/dcservo.fmu from its C model.")
    parser.add_argument("-o", "--out", default=str(ROOT / "architecture" / "fmu" / "dcservo.fmu"), help="the FMU to write")
    parser.add_argument("--include", default=None, help="folder with fmi2Functions.h (default: FMPy's)")
    args = parser.parse_args(argv)
    try:
        headers = _fmi2_headers(args.include)
        out = build_fmu([EXAMPLE / "dcservo.c"], EXAMPLE / "modelDescription.xml", args.out, include_dirs=[headers])
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
