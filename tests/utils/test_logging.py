import io
import logging
import re
import sys

import pytest
import torch

from controllers.option_analytics import option_stats
from hardening_support import fill_disk, mounted_tmpfs
from utils.logging import COMPACT_STATS, Logger, get_console_logger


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


class RecordingRun:
    """A sacred run's ``log_scalar`` and ``info``: what reaches metrics.json."""

    def __init__(self):
        self.scalars: list[tuple[str, float, int]] = []
        self.info: dict = {}

    def log_scalar(self, key: str, value: float, t: int) -> None:
        self.scalars.append((key, value, t))


def block_of(console_metrics: str, stats: dict[str, list[float]], sacred_run=None) -> list[str]:
    """The lines of one console block after logging ``stats`` (each value at its own step)."""
    stream = io.StringIO()
    console = logging.getLogger(f"test_console_block_{console_metrics}")
    console.handlers = [logging.StreamHandler(stream)]
    console.setLevel(logging.INFO)
    console.propagate = False
    logger = Logger(console, console_metrics)
    logger.setup_sacred(sacred_run)
    for key, values in stats.items():
        for t, value in enumerate(values):
            logger.log_stat(key, value, t)
    logger.print_recent_stats("t_env 2000 / 3000 | 900 env steps/s | elapsed 0m 02s | left 0m 01s")
    assert not logger.recent  # a block covers what was logged since the last one
    return stream.getvalue().rstrip("\n").split("\n")


def diomix_stats() -> dict[str, list[float]]:
    """The stat names one log interval of DIOMIX on SMAX logs (runner, learner, test-phase option
    analytics with their per-agent and ``_incl_initial`` entries), with simple values."""
    options = torch.tensor([[[0, 1], [0, 1], [1, 1]]])  # [B=1, T=3, N=2]
    analytics = option_stats(options, torch.zeros_like(options), torch.ones(1, 3), n_options=2, n_actions=3)
    stats = {f"test_{key}": [value] for key, value in analytics.items()}
    stats.update({f"test_{key}_incl_initial": [0.0] for key in ("option_duration_mean", "option_switch_rate")})
    stats.update({"return_mean": [1.0, 2.0], "return_std": [0.5], "ep_length_mean": [20.0], "won_mean": [0.25],
                  "epsilon": [0.9], "test_return_mean": [4.0], "test_return_std": [1.0], "test_won_mean": [0.5],
                  "test_ep_length_mean": [30.0], "loss": [0.125], "loss_td": [0.1], "loss_omega": [0.05],
                  "loss_lambda": [0.01], "td_error_abs": [0.3], "grad_norm": [2.0], "q_abs_max": [1.5],
                  "option_td_error_abs": [0.2], "episode": [64.0]})
    stats["test_option_switch_rate"] = [0.2]
    stats["test_option_duration_mean"] = [3.5]
    return stats


def test_the_compact_block_shows_exactly_the_compact_stats_and_no_per_agent_one():
    stats = diomix_stats()
    assert any("agent" in key for key in stats) and len(stats) > 30
    run = RecordingRun()
    header, *rest = block_of("compact", stats, run)
    assert header == "t_env 2000 / 3000 | 900 env steps/s | elapsed 0m 02s | left 0m 01s"
    assert rest == ["  return 1.5 | test return 4 | win rate 0.25 | test win rate 0.5 | loss 0.125 | epsilon 0.9 | "
                    "option switch rate 0.2 | option duration 3.5"]
    assert [label for _, label in COMPACT_STATS] == ["return", "test return", "win rate", "test win rate", "loss",
                                                     "epsilon", "option switch rate", "option duration"]
    # sacred (and TensorBoard) still get every stat
    assert {key for key, _, _ in run.scalars} == set(stats)
    assert len(run.scalars) == sum(len(values) for values in stats.values())


def test_the_compact_block_leaves_out_the_stats_a_run_does_not_log():
    """QMIX on an env without wins: no win rate, no option stats, and no placeholders for them."""
    stats = {"return_mean": [3.0], "test_return_mean": [2.0], "loss": [0.5], "epsilon": [0.05], "q_taken_mean": [1.0]}
    assert block_of("compact", stats)[1:] == ["  return 3 | test return 2 | loss 0.5 | epsilon 0.05"]
    assert block_of("compact", {}) == ["t_env 2000 / 3000 | 900 env steps/s | elapsed 0m 02s | left 0m 01s"]


def test_all_prints_every_stat_four_per_line_as_before():
    stats = {"loss": [0.5], "epsilon": [1.0], "test_option_usage_agent0_option1": [0.25], "return_mean": [1.0, 2.0],
             "q_taken_mean": [-1.0]}
    assert block_of("all", stats) == [
        "t_env 2000 / 3000 | 900 env steps/s | elapsed 0m 02s | left 0m 01s",
        "               epsilon:     1.0000\t                  loss:     0.5000\t          q_taken_mean:    -1.0000\t"
        "           return_mean:     1.5000",
        "test_option_usage_agent0_option1:     0.2500",
    ]
