"""The quick start's check: a 90 % phase within the wall-clock limit and a high last-3 mean, per seed."""
from runs.archive import ArchivedRun, write_archive
from tools.quick_start_check import main

START = "2026-12-22T11:00:00"


def a_seed(seed, won, minutes, dated=True):
    steps = [20000 * (i + 1) for i in range(len(won))]
    stamps = [f"2026-12-22T11:{m:02d}:00" for m in minutes]
    returns = {"steps": steps, "values": [10.0 + w for w in won]}
    if dated:
        returns["timestamps"] = stamps
    metrics = {"test_won_mean": {"steps": steps, "values": won}, "test_return_mean": returns,
               "test_option_switch_rate": {"steps": steps, "values": [0.3] * len(won)}}
    config = {"name": "diomix_quick", "env": "smax", "env_args": {"map_name": "3m"}, "seed": seed}
    return ArchivedRun(f"diomix_quick_smax_3m_seed{seed}_0123456789ab", config, metrics, START)


def test_a_seed_holds_only_with_a_target_phase_in_time_and_a_high_final_mean(tmp_path, capsys):
    runs = [a_seed(100, [0.5, 0.91, 0.85, 0.8, 0.82], [1, 2, 3, 4, 5]),     # 90 % at 2 min, last-3 0.82
            a_seed(101, [0.5, 0.7, 0.8, 0.92, 0.9], [2, 4, 6, 8, 10]),     # 90 % only at 8 min
            a_seed(102, [0.5, 0.95, 0.7, 0.7, 0.7], [1, 2, 3, 4, 5]),      # in time, but last-3 0.70
            a_seed(103, [0.5, 0.95, 0.9, 0.9, 0.9], [1, 2, 3, 4, 5], dated=False)]
    path = write_archive(tmp_path / "quick.json", runs)
    assert main([str(path), "--seeds", "100-104", "--need", "1"]) == 0
    out = capsys.readouterr().out
    rows = {line.split(" | ")[0].strip("| "): line for line in out.splitlines() if line.startswith("| 10")}
    assert rows["100"].endswith("| yes |") and "| 40k | 2 min 00 s |" in rows["100"]
    assert "no phase >= 0.9 within 300 s" in rows["101"] and "last-3 mean" not in rows["101"]
    assert "last-3 mean < 0.8" in rows["102"] and "within" not in rows["102"]
    assert "no timestamps" in rows["103"]
    assert "1 of 5 seeds hold (need 1): the check holds; not in the archive: seeds 104" in out
    assert main([str(path), "--seeds", "100-103", "--within", "600"]) == 0
    assert "2 of 4 seeds hold (need 8): the check does not hold" in capsys.readouterr().out
