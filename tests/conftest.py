"""Shared helpers: build a model from YAML text, simulate it, run the CLI."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import simparc

ROOT = Path(__file__).resolve().parent.parent
MS = 1_000_000
US = 1_000


def model(text: str, overrides: tuple[str, ...] = ()):
    return simparc.loads(textwrap.dedent(text), "test.yaml", overrides)


def simulate(text: str, seed: int | None = None, overrides: tuple[str, ...] = ()):
    return simparc.simulate(model(text, overrides), seed=seed)


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "simparc.cli", *args], capture_output=True, text=True, cwd=cwd or ROOT)


@pytest.fixture
def write(tmp_path: Path):
    """Write a YAML text to a file in the test's folder and return its path."""

    def _write(text: str, name: str = "arch.yaml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text), encoding="utf-8")
        return p

    return _write
