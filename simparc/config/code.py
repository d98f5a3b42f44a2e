"""Task and plant code named ``module:Name``: importing it, and the trial instance that checks a
task's ``params`` suit its code before anything runs."""

from __future__ import annotations

import importlib
from typing import Any

from .schema import Task
from .types import REMOTE_CODE

__all__ = ["resolve_code", "task_code_problem"]


def resolve_code(ref: str) -> Any:
    """Import ``module:Name``; ``ImportError``/``AttributeError`` with a short message on failure."""
    module_name, _, attr = ref.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attr)


def task_code_problem(task: Task) -> tuple[str, str] | None:
    """The key (``code`` or ``params``) and message of what is wrong with a task's local code:
    it cannot be imported, is neither a class nor a function, or a class refuses the task's
    ``params``. ``None`` when the task has no local code or it is fine."""
    if task.code is None or task.code.startswith(REMOTE_CODE):
        return None
    try:
        obj = resolve_code(task.code)
    except Exception as exc:  # an import of user code can raise anything
        return "code", f"cannot import {task.code!r}: {type(exc).__name__}: {exc}"
    if isinstance(obj, type):
        try:
            obj(**task.params)  # the parameters must suit the code (a trial instance)
        except Exception as exc:  # user code: anything
            return "params", f"{task.code} rejects its params: {type(exc).__name__}: {exc}"
    elif not callable(obj):
        return "code", f"{task.code!r} is neither a class nor a function"
    return None
