from utils.timing import ProgressClock, format_seconds


def test_format_seconds():
    assert format_seconds(3725) == "1h 02m 05s"
    assert format_seconds(89) == "1m 29s"


def test_time_left_ignores_a_slow_start():
    """1,000 env steps of start-up in 100 s (compilation, the first rollout), then 1,000 steps/s:
    the estimate is the steps left at the steady rate, not at the first interval's 10 steps/s."""
    clock = ProgressClock(t_start=0, t_max=100_000, start=0.0)
    rate, left = clock.tick(1_000, now=100.0)
    assert (rate, left) == (10.0, "-")  # no estimate from the start-up alone
    assert clock.tick(11_000, now=110.0) == (1_000.0, "1m 29s")  # 89,000 steps left at 1,000/s
    assert clock.tick(51_000, now=150.0) == (1_000.0, "0m 49s")
    assert clock.tick(100_000, now=199.0)[1] == "0m 00s"


def test_a_resumed_loop_counts_from_its_own_start():
    clock = ProgressClock(t_start=40_000, t_max=50_000, start=10.0)
    assert clock.tick(41_000, now=20.0) == (100.0, "-")
    assert clock.tick(45_000, now=22.0) == (2_000.0, "0m 02s")
