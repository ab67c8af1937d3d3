"""Calls into a dispatcher's code, guarded: whatever a user's module raises (an exception, or
``SystemExit`` from a stray ``sys.exit``) becomes a :class:`~rhcsumo.errors.DispatcherError`
that names the dispatcher, the file and line it came from, and the call, so that the run fails
with a one-line reason while the other runs of a sweep go on. A real Ctrl-C
(``KeyboardInterrupt``) and the project's own errors pass through unchanged.
"""

from __future__ import annotations

import inspect
import traceback
from collections.abc import Callable
from typing import Any

from rhcsumo.errors import DispatcherError, RhcsumoError, clip


def source_file(obj: Any) -> str:
    """The file that defines ``obj``'s class (``'?'`` when it cannot be told)."""
    try:
        return inspect.getsourcefile(obj if isinstance(obj, type) else type(obj)) or "?"
    except TypeError:
        return "?"


def where_raised(exc: BaseException, file: str) -> str:
    """``FILE line N`` of the innermost frame of ``exc``'s traceback in ``file``, else of the
    innermost frame of all."""
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if f.filename == file] or frames[-1:]
    if not mine:
        return file
    return f"{mine[-1].filename} line {mine[-1].lineno}"


def describe(exc: BaseException) -> str:
    """``Type: message``; for ``SystemExit`` what ``sys.exit`` was given."""
    if isinstance(exc, SystemExit):
        return f"SystemExit({clip(exc.code)}): a dispatcher must not exit the process"
    text = " ".join(str(exc).split())  # one line, whatever the message holds
    return f"{type(exc).__name__}: {clip(text, quote=False)}" if text else type(exc).__name__


def dispatcher_name(dispatcher: Any) -> str:
    """The dispatcher's ``label``, else its class's name."""
    return str(getattr(dispatcher, "label", type(dispatcher).__name__))


def guarded_call(dispatcher: Any, call: str, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)``, with what it raises turned into a :class:`DispatcherError` (module doc)
    that names ``dispatcher`` (:func:`dispatcher_name`) and the file of its class, and
    ``call``, what the loop was doing (``plan at 61230 s``)."""
    try:
        return fn(*args)
    except (KeyboardInterrupt, RhcsumoError):
        raise
    except (Exception, SystemExit) as exc:
        file = source_file(dispatcher)
        raise DispatcherError(
            f"dispatcher {dispatcher_name(dispatcher)}: {call} raised {describe(exc)} "
            f"(at {where_raised(exc, file)})"
        ) from exc
