"""Ctrl-C inside a Dr.Jit symbolic loop comes out of Dr.Jit as a
RuntimeError caused by the KeyboardInterrupt; the runner and the CLI must
treat it as the interruption it is (finished cells kept, exit 130), not as
a crash."""

import pytest

from bench.executors import InProcess
from infra.interrupt import interrupted


def _loop_interrupted():
    """A real Dr.Jit symbolic loop whose body is interrupted while traced."""
    import drjit as dr
    from methods.mitsuba_backend import mitsuba

    mitsuba()
    from drjit.auto import Int

    def body(i):
        raise KeyboardInterrupt

    dr.while_loop((Int(0, 1),), lambda i: i < 10, body)


def test_drjit_wraps_the_interrupt_and_interrupted_sees_it():
    with pytest.raises(RuntimeError) as caught:
        _loop_interrupted()
    assert not isinstance(caught.value, KeyboardInterrupt)  # what Dr.Jit 1.5 does, the reason for this module
    assert interrupted(caught.value)


def test_interrupted_walks_the_chain_and_nothing_else():
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise ValueError("outer") from inner
    except ValueError as exc:
        assert interrupted(exc)
    assert not interrupted(RuntimeError("a real failure"))
    chained = RuntimeError("a")
    chained.__context__ = RuntimeError("b")
    assert not interrupted(chained)
    looped = RuntimeError("c")
    looped.__context__ = looped  # a cycle ends the walk
    assert not interrupted(looped)


def test_an_in_process_task_interrupted_inside_a_loop_is_an_interruption():
    executor = InProcess()
    future = executor.submit(_loop_interrupted)
    with pytest.raises(KeyboardInterrupt):
        list(executor.as_completed([future]))
    assert not executor.finished(future)  # not recorded as done: the next run computes it


def test_the_cli_exits_130_for_an_interrupt_wrapped_by_drjit(monkeypatch, capsys):
    import cli.commands.methods as command
    import cli.main

    def run(args):
        _loop_interrupted()

    monkeypatch.setattr(command, "run", run)
    assert cli.main.main(["methods"]) == 130
    assert "interrupted" in capsys.readouterr().err
