import io
import sys

from utils.logging import get_console_logger


def test_console_follows_the_current_stderr(monkeypatch):
    """A logger made before sacred swaps sys.stderr must still reach the run's captured output."""
    logger = get_console_logger()
    swapped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", swapped)
    logger.info("t_env 5 / 10")
    assert "t_env 5 / 10" in swapped.getvalue()
