import io
import re
import sys

import pytest

from hardening_support import fill_disk, mounted_tmpfs
from utils.logging import Logger, get_console_logger


def test_console_follows_the_current_stderr(monkeypatch):
    """A logger made before sacred swaps sys.stderr must still reach the run's captured output."""
    logger = get_console_logger()
    swapped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", swapped)
    logger.info("t_env 5 / 10")
    assert "t_env 5 / 10" in swapped.getvalue()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")  # the writer thread's own ENOSPC
def test_a_full_disk_under_tensorboard_names_the_event_folder(tmp_path):
    """TensorBoard's writer thread reports a full disk as a bare ENOSPC; the run's error names the folder."""
    with mounted_tmpfs(tmp_path / "disk", size_kib=64) as disk:
        logger = Logger(get_console_logger())
        logger.setup_tb(disk / "tb_logs" / "tok")
        fill_disk(disk)
        with pytest.raises(OSError, match=re.escape(f"No space left on device: '{disk / 'tb_logs' / 'tok'}'")):
            for t in range(10_000):  # the writer thread fails; a later call or close() re-raises its error
                logger.log_stat("return_mean", 1.0, t)
            logger.close()
