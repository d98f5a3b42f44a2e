"""What the ``simparc`` program sets for its own process: numpy's huge-page hint off (a page
fault in a large array may otherwise wait for the kernel to compact memory), unless the user
chose it with ``NUMPY_MADVISE_HUGEPAGE``."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from .conftest import ROOT

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="numpy hints huge pages on Linux only")

GET = """
try:
    from numpy._core.multiarray import _get_madvise_hugepage
except ImportError:
    from numpy.core.multiarray import _get_madvise_hugepage
"""


def _python(code: str, hint: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if hint is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = hint
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_numpy_imported_before_loses_its_hint():
    code = "import os, numpy\n" + GET + "assert _get_madvise_hugepage()\n"
    code += "from simparc.clikit import no_huge_page_hint\nno_huge_page_hint()\n"
    code += "print(_get_madvise_hugepage(), os.environ['NUMPY_MADVISE_HUGEPAGE'])"
    assert _python(code, None) == ["False", "0"]


def test_every_command_turns_the_hint_off_for_numpy_imported_later():
    code = "import sys\nfrom click.testing import CliRunner\nfrom simparc.cli import main\n"
    code += "assert 'numpy' not in sys.modules\n"
    code += "r = CliRunner().invoke(main, ['validate', 'architecture/auv_vortex.yaml'])\n"
    code += "import numpy\n" + GET + "print(r.exit_code, _get_madvise_hugepage())"
    assert _python(code, None) == ["0", "False"]


@pytest.mark.parametrize("hint", ["1", "0"])
def test_the_users_choice_is_kept(hint):
    code = "import os, numpy\n" + GET + "from simparc.clikit import no_huge_page_hint\nno_huge_page_hint()\n"
    code += "print(int(_get_madvise_hugepage()), os.environ['NUMPY_MADVISE_HUGEPAGE'])"
    assert _python(code, hint) == [hint, hint]
