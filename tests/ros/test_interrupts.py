"""Signals in the CLI's main thread: an interrupt is never lost (goal_ros.interrupts)."""

import os
import signal
import threading

import pytest

from goal_ros import interrupts
from goal_ros.interrupts import Interrupted, interrupts_raise


class _SignalsInDel:
    """Sends a signal from ``__del__``, where Python prints an exception and drops it (as in
    the at-fork handler that lost a SIGTERM while `goal demo` started a node)."""

    def __init__(self, sig):
        self.sig = sig

    def __del__(self):
        os.kill(os.getpid(), self.sig)
        for _ in range(1000):        # give the interpreter a bytecode boundary to run the handler
            pass


@pytest.mark.filterwarnings('ignore::pytest.PytestUnraisableExceptionWarning')  # the point
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_swallowed_by_python_is_raised_by_the_next_check(sig):
    with interrupts_raise():
        obj = _SignalsInDel(sig)
        del obj                                     # the handler's exception is dropped here
        with pytest.raises(Interrupted):
            interrupts.check()
        interrupts.check()                          # raised once, then nothing is pending


def test_a_handled_interrupt_is_not_raised_twice():
    with interrupts_raise():
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
        interrupts.acknowledge()                    # the cleanup starts
        interrupts.check()


def test_wait_returns_on_the_event_and_raises_a_pending_interrupt():
    ev = threading.Event()
    threading.Timer(0.05, ev.set).start()
    assert interrupts.wait(ev, 5.0) is True
    assert interrupts.wait(threading.Event(), 0.05) is False
    with interrupts_raise():
        interrupts._PENDING.set()                   # as the handler leaves it
        with pytest.raises(Interrupted):
            interrupts.wait(threading.Event(), 5.0)


def test_the_previous_handlers_come_back():
    before = signal.getsignal(signal.SIGTERM)
    with interrupts_raise():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
