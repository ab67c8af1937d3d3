"""A dispatcher's own code that fails: whatever it raises, at import, when built or in a call,
becomes one clear line that names the dispatcher, the file and the call; Ctrl-C and the
project's own errors pass through."""

from __future__ import annotations

import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rhcsumo.config.dispatchers import import_class
from rhcsumo.control.dispatcher import BaseDispatcher
from rhcsumo.control.guarded import guarded_call
from rhcsumo.errors import DispatcherError, SolveError
from tests.control.test_loop import _context, _requests, _run


class _Mine:
    """A dispatcher as far as the guard cares: a label, and a class in this file."""

    label = "mine"


MINE = _Mine()
_EXCEPTIONS = [ValueError, RuntimeError, ZeroDivisionError, KeyError, MemoryError, OSError]


@settings(max_examples=100, deadline=None)
@given(kind=st.sampled_from(_EXCEPTIONS), message=st.text(max_size=300))
def test_any_exception_becomes_one_line_naming_the_dispatcher_and_the_call(kind, message):
    def fail():
        raise kind(message)

    with pytest.raises(DispatcherError) as caught:
        guarded_call(MINE, "plan at 30 s", fail)
    text = str(caught.value)
    assert text.startswith(f"dispatcher mine: plan at 30 s raised {kind.__name__}")
    assert "\n" not in text and "\r" not in text and len(text) < 600
    assert f"{__file__} line" in text  # where it was raised
    assert isinstance(caught.value.__cause__, kind)


@pytest.mark.parametrize("code", [0, 1, None, "bye"])
def test_sys_exit_in_a_call_is_a_failure_not_an_exit(code):
    with pytest.raises(DispatcherError, match=r"raised SystemExit\(.*\): a dispatcher must not"):
        guarded_call(MINE, "match at 60 s", sys.exit, code)


def test_ctrl_c_and_the_projects_own_errors_pass_through():
    def interrupt():
        raise KeyboardInterrupt

    def solver():
        raise SolveError("no solution")

    with pytest.raises(KeyboardInterrupt):
        guarded_call(MINE, "plan", interrupt)
    with pytest.raises(SolveError, match="no solution"):
        guarded_call(MINE, "plan", solver)
    assert guarded_call(MINE, "plan", len, [1, 2]) == 2


class _ExitsInMatch(BaseDispatcher):
    def match(self, now_s, fleet, open_requests, repositioned):
        if now_s >= 60:
            sys.exit(0)
        return super().match(now_s, fleet, open_requests, repositioned)


class _RaisesInPlan(BaseDispatcher):
    def plan(self, now_s, fleet, open_requests):
        return [1 / 0]


def test_the_loop_names_the_file_line_and_call_of_a_dispatcher_that_fails():
    context = _context(["a"], ["e0"])
    with pytest.raises(DispatcherError) as caught:
        _run(_ExitsInMatch(context), ["a"], ["e0"], _requests([]))
    assert "dispatcher t: match at 60 s raised SystemExit(0)" in str(caught.value)
    assert f"{__file__} line" in str(caught.value)
    with pytest.raises(DispatcherError, match=r"plan at 30 s raised ZeroDivisionError"):
        _run(_RaisesInPlan(context), ["a"], ["e0"], _requests([]))


@pytest.mark.parametrize(
    ("body", "said"),
    [
        ("import sys\nsys.exit(0)\n", "it called sys.exit(0)"),
        ("raise SystemExit('no')\n", "it called sys.exit('no')"),
        ("raise RuntimeError('broken\\nacross lines')\n", "RuntimeError: broken"),
        ("import no_such_module_anywhere\n", "ModuleNotFoundError"),
    ],
)
def test_a_module_that_fails_or_exits_at_import_is_a_clear_error(tmp_path, body, said):
    path = tmp_path / "mine.py"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(ValueError, match=r"importing .*mine\.py failed") as caught:
        import_class(f"{path}:Mine")
    assert said in str(caught.value) and "\n" not in str(caught.value)


def test_a_failing_tables_or_summary_is_logged_and_kept_not_fatal():
    from rhcsumo.experiment.run import _dispatcher_extra

    class Broken(BaseDispatcher):
        def tables(self):
            raise RuntimeError("no tables today")

        def summary(self):
            sys.exit(3)

    broken = Broken(_context(["a"], ["e0"]))
    out: dict = {}
    assert _dispatcher_extra(broken, "tables", out) == {}
    assert _dispatcher_extra(broken, "summary", out) == {}
    assert out["dispatcher_tables_error"].startswith("dispatcher t: tables() raised RuntimeError")
    assert "SystemExit(3)" in out["dispatcher_summary_error"]
    assert _dispatcher_extra(object(), "tables", out) == {}  # none at all: nothing
