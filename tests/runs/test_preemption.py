"""Signal handling: graceful in the training loop, immediate outside it and on a second signal."""
import os
import signal
import time

import pytest

from runs.preemption import Aborted, StopRequest


def deliver(signum: int) -> None:
    """Send ``signum`` to this process and let Python run its handler."""
    os.kill(os.getpid(), signum)
    time.sleep(0.05)


def test_first_signal_is_recorded_second_aborts_and_handlers_are_restored():
    before = signal.getsignal(signal.SIGTERM)
    with StopRequest() as stop:
        deliver(signal.SIGTERM)
        assert stop.signum == signal.SIGTERM
        with pytest.raises(Aborted, match="aborted by a second SIGHUP") as err:
            deliver(signal.SIGHUP)
        assert err.value.signum == signal.SIGHUP
    assert signal.getsignal(signal.SIGTERM) is before


def test_outside_the_training_loop_the_first_signal_aborts():
    with StopRequest(graceful=False):
        with pytest.raises(Aborted, match="^aborted by SIGTERM$"):
            deliver(signal.SIGTERM)
        with pytest.raises(KeyboardInterrupt):  # Aborted is one: sacred records INTERRUPTED
            deliver(signal.SIGINT)


def test_once_the_stop_is_committed_a_signal_no_longer_aborts_until_the_outermost_request_exits():
    with StopRequest(graceful=False):  # main.py's, around sacred
        with StopRequest() as stop:  # run.train's, around the loop
            deliver(signal.SIGTERM)
            stop.commit()  # the stop's checkpoint begins
            deliver(signal.SIGINT)  # only logged
        deliver(signal.SIGHUP)  # sacred records the stop: only logged
        assert stop.signum == signal.SIGTERM
    with StopRequest(graceful=False):  # a later run in this process starts uncommitted
        with pytest.raises(Aborted, match="^aborted by SIGTERM$"):
            deliver(signal.SIGTERM)
