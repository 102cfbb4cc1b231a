"""Ctrl-C inside a library call that reports it as another exception is still Ctrl-C."""

import os
import signal

import pytest

import nimc_toolbox.cli._filter as filter_command
from nimc_toolbox.cli import EXIT_INTERRUPTED, main


def _casadi_like(args):
    """What a user trial saw: the SIGINT, caught inside a SWIG call, comes out as another error."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10_000_000):  # the handler runs between bytecodes
            pass
    except KeyboardInterrupt:
        raise NotImplementedError(
            "Wrong number or type of arguments for function 'Function_call'"
        ) from None
    raise AssertionError("no SIGINT arrived")


@pytest.mark.skipif(not hasattr(signal, "SIGINT") or os.name != "posix", reason="POSIX signals")
def test_an_interrupt_reported_as_another_error_exits_as_interrupted(monkeypatch, capsys):
    monkeypatch.setattr(filter_command, "run", _casadi_like)
    assert main(["filter", "--ts", "2"]) == EXIT_INTERRUPTED
    assert "interrupted; earlier results are left as they were" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_the_same_error_without_an_interrupt_is_not_called_one(monkeypatch):
    def broken(args):
        raise NotImplementedError("a real bug keeps its traceback")

    monkeypatch.setattr(filter_command, "run", broken)
    with pytest.raises(NotImplementedError, match="real bug"):
        main(["filter", "--ts", "2"])
