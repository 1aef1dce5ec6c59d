"""A run in a forked child: its value, its exception as one line, a timeout, a crash, no leaks."""
import os
import signal
import time

import pytest

from ompl_lqr.sweep.isolation import call, failure_line

STATE = {"touched": False}


def _pid(_):
    return os.getpid()


def _boom(_):
    raise ValueError("first line\nsecond line")


def _sleep(seconds):
    time.sleep(seconds)
    return "woke"


def _die(_):
    os.kill(os.getpid(), signal.SIGKILL)


def _touch(_):
    STATE["touched"] = True
    return STATE["touched"]


def test_fork_returns_the_value_from_another_process():
    outcome = call(_pid, None)
    assert outcome.status == "ok" and outcome.value != os.getpid()


def test_exceptions_become_one_line_errors():
    for isolate in ("fork", "none"):
        outcome = call(_boom, None, isolate=isolate)
        assert (outcome.status, outcome.message) == ("error", "ValueError: first line second line")


def test_a_run_past_its_timeout_is_killed():
    outcome = call(_sleep, 60.0, timeout=0.5)
    assert outcome.status == "timeout" and "0.5 s" in outcome.message


def test_a_child_that_dies_is_an_error_and_the_parent_lives():
    outcome = call(_die, None)
    assert outcome.status == "error" and "SIGKILL" in outcome.message


def test_the_child_state_never_reaches_the_parent():
    assert call(_touch, None).value is True
    assert STATE["touched"] is False
    assert call(_touch, None, isolate="none").value is True and STATE["touched"] is True
    STATE["touched"] = False


def test_one_line_is_bounded():
    assert len(failure_line(RuntimeError("x" * 1000))) == 300
    assert failure_line(KeyError()) == "KeyError"


def test_unknown_isolation_is_refused():
    with pytest.raises(ValueError, match="isolate"):
        call(_pid, None, isolate="thread")


def _spin(seconds):
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass
    return "spun"


def test_the_childs_cpu_time_is_measured():
    outcome = call(_spin, 0.3)
    assert outcome.value == "spun" and outcome.cpu_s >= 0.25
    assert call(_pid, None).cpu_s < outcome.cpu_s
