"""The env-setting rule: bootstrap intervals of the seeds' mean, disjoint intervals or a flipped clear order."""
import numpy as np
import pytest

from runs.archive import ArchivedRun, write_archive
from tools.setting_check import bootstrap_interval, main


def a_run(alg, seed, finals, version=None, map_name="2s3z"):
    """A run whose test returns end with ``finals``; ``version`` None: a config from before the key."""
    steps = [50000 * (i + 1) for i in range(len(finals) + 2)]
    metrics = {"test_return_mean": {"steps": steps, "values": [0.0, 0.0, *finals]}}
    env_args = {"map_name": map_name, **({"jaxmarl_version": version} if version else {})}
    config = {"name": alg, "env": "smax", "env_args": env_args, "seed": seed}
    return ArchivedRun(f"{alg}_smax_{map_name}_seed{seed}_{version or 'old'}", config, metrics,
                       f"2026-12-22T1{seed}:00:00")


def check(tmp_path, runs, *extra):
    path = write_archive(tmp_path / "runs.json", runs)
    return main([str(path), "--key", "env_args.jaxmarl_version", "--values", "0.2.0,0.0.2",
                 "--default", "0.2.0", *extra])


def test_the_interval_is_the_percentile_bootstrap_of_the_mean_not_a_normal_band():
    # three seeds: all-low and all-high draws each have chance 1/27 > 2.5 %, so the interval is the range
    assert bootstrap_interval(np.array([1.0, 2.0, 3.0]), 10000) == (1.0, 3.0)
    # a mean +- 1.96 standard errors would reach below 0 here; the bootstrap never leaves the data's range
    low, high = bootstrap_interval(np.array([0.0, 0.0, 0.0, 0.0, 10.0]), 10000)
    assert low == 0.0 and 4.0 <= high <= 6.0


def test_disjoint_intervals_make_the_setting_matter_and_old_configs_read_as_the_default(tmp_path, capsys):
    runs = [a_run("qmix", s, [v] * 3) for s, v in enumerate([5.0, 6.0, 7.0])]
    runs += [a_run("qmix", s, [v] * 3, "0.0.2") for s, v in enumerate([8.0, 9.0, 10.0])]
    assert check(tmp_path, runs) == 0
    out = capsys.readouterr().out
    assert "| 2s3z | qmix | 0.2.0 | 3 | 5.00, 6.00, 7.00 | 6.00 | [5.00, 7.00] |" in out
    assert "2s3z: matters: qmix: the intervals under 0.2.0 and 0.0.2 do not overlap" in out
    assert "verdict: env_args.jaxmarl_version matters on 2s3z" in out


def test_only_the_last_phases_count(tmp_path, capsys):
    # the same last three phases under both versions; an earlier phase differs a lot
    runs = [a_run("qmix", s, [0.0, 5.0, 6.0, 7.0]) for s in range(3)]
    runs += [a_run("qmix", s, [100.0, 5.0, 6.0, 7.0], "0.0.2") for s in range(3)]
    assert check(tmp_path, runs) == 0
    assert "verdict: env_args.jaxmarl_version does not matter" in capsys.readouterr().out
    assert check(tmp_path, runs, "--last", "4") == 0
    assert "matters on 2s3z" in capsys.readouterr().out


def test_a_missing_seed_is_an_error_naming_the_group(tmp_path, capsys):
    runs = [a_run("qmix", s, [5.0] * 3) for s in range(3)] + [a_run("qmix", s, [5.0] * 3, "0.0.2") for s in range(2)]
    assert check(tmp_path, runs) == 2
    assert "qmix on 2s3z with 0.0.2: no run of seeds 2" in capsys.readouterr().err


@pytest.mark.parametrize("flags", [["--values", "0.2.0"], ["--last", "0"]])
def test_bad_flags_are_refused(tmp_path, flags):
    path = write_archive(tmp_path / "runs.json", [a_run("qmix", 0, [1.0] * 3)])
    with pytest.raises(SystemExit):
        main([str(path), "--key", "env_args.jaxmarl_version", "--values", "0.2.0,0.0.2", *flags])
