"""The sweep planner without Ray: grid expansion, run keys, completed-run detection, retries."""
import json
from datetime import timedelta

import pytest

from runs.archive import ArchivedRun, write_archive
from runs.records import utc_now
from sweeps.plan import (Grid, RetryBook, RunSpec, SweepError, configs_agree, expected_config, find_archived,
                         find_completed, load_grid_file, parse_override_items, parse_seeds)


def write_record(results, spec, status="COMPLETED", run_id=1, heartbeat_age_s=None, **changes):
    """A sacred record of ``spec`` as main.py would write it (config.json = the built config),
    with a heartbeat ``heartbeat_age_s`` seconds old where given."""
    config = {**expected_config(spec), **changes}
    run_dir = results / "sacred" / spec.env / config["name"] / str(run_id)
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps(config))
    run = {"status": status, "start_time": "2026-01-01T00:00:00"}
    if heartbeat_age_s is not None:
        run["heartbeat"] = (utc_now() - timedelta(seconds=heartbeat_age_s)).isoformat()
    (run_dir / "run.json").write_text(json.dumps(run))
    return run_dir


def test_parse_seeds():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("7,0-1,1") == [0, 1, 7]
    assert parse_seeds(4) == [4] and parse_seeds([2, 1]) == [1, 2]
    for bad in ("3-1", "a", ""):
        with pytest.raises(SweepError):
            parse_seeds(bad)


def test_grid_expands_seed_major_with_tags():
    grid = Grid(["diomix", "qmix"], ["smax_3m"], [0, 1], {"t_max": 1000}, {"beta_lambda": [0, 0.1]})
    specs = grid.expand()
    assert len(specs) == 2 * 1 * 2 * 2
    assert [s.seed for s in specs] == [0] * 4 + [1] * 4
    first = specs[0]
    assert (first.alg, first.env, first.tags) == ("diomix", "smax_3m", (("beta_lambda", 0),))
    assert first.argv() == ["--config=diomix", "--env-config=smax_3m", "with", "seed=0", "beta_lambda=0", "t_max=1000"]
    assert len({s.key for s in specs}) == len(specs)
    with pytest.raises(SweepError, match="--seeds"):
        Grid(["qmix"], ["mpe_spread"], [0], {"seed": 3}).expand()


def test_run_key_is_stable_and_ignores_order_and_execution_keys():
    a = RunSpec("qmix", "mpe_spread", 1, tuple(sorted(parse_override_items(["lr=0.001", "t_max=500"]).items())))
    b = RunSpec("qmix", "mpe_spread", 1, (("lr", 0.001), ("t_max", 500), ("torch_threads", 1),
                                          ("local_results_path", "/elsewhere"), ("console_metrics", "all")))
    assert a.key == b.key and len(a.key) == 12
    assert a.key != RunSpec("qmix", "mpe_spread", 2, a.overrides).key
    assert a.key != RunSpec("vdn", "mpe_spread", 1, a.overrides).key


def test_override_values_round_trip_through_main_argv():
    spec = RunSpec("qmix", "smax_3m", 0, (("env_args.map_name", "8m"), ("lr", 1e-05), ("use_cuda", True)))
    config = expected_config(spec)
    assert config["env_args"]["map_name"] == "8m" and config["lr"] == 1e-05 and config["use_cuda"] is True


def test_grid_file(tmp_path):
    path = tmp_path / "fig6c.yaml"
    path.write_text("algs: diomix\nenvs: [smax_3m]\nseeds: 0-2\noverrides: {t_max: 5000}\n"
                    "grid:\n  beta_lambda: [0, 0.01]\n")
    grid = load_grid_file(path)
    assert (grid.algs, grid.envs, grid.seeds) == (["diomix"], ["smax_3m"], [0, 1, 2])
    assert grid.overrides == {"t_max": 5000} and grid.grid == {"beta_lambda": [0, 0.01]}
    assert len(grid.expand()) == 6
    path.write_text("algs: [qmix]\nenvs: [mpe_spread]\nsede: 1\n")
    with pytest.raises(SweepError, match="sede"):
        load_grid_file(path)


def test_completed_runs_are_found_by_config(tmp_path):
    results = tmp_path / "results"
    base = {"t_max": 500, "local_results_path": str(results)}
    specs = Grid(["qmix"], ["mpe_spread"], [0, 1, 2], base).expand()
    configs = {s.key: expected_config(s) for s in specs}
    done = write_record(results, specs[0], run_id=1)
    write_record(results, specs[1], status="FAILED", run_id=2)
    write_record(results, specs[2], run_id=3, t_max=900)  # same seed, other budget: not this spec
    write_record(results, specs[2], run_id=4, torch_threads=7, use_tensorboard=False)  # execution keys only
    found = find_completed(specs, configs)
    assert found == {specs[0].key: done, specs[2].key: results / "sacred" / "mpe_spread" / "qmix" / "4"}


def without(config, *keys):
    return {k: v for k, v in config.items() if k not in keys}


def test_a_record_is_a_specs_run_only_when_its_whole_config_is():
    """name, env, every env_args entry, seed and every override must be in the record and agree; a
    key the record lacks must be one added since, whose value in the spec is what the code did before it."""
    expected = expected_config(RunSpec("qmix", "smax_2s3z", 1, (("lr", 0.0005),)))
    assert configs_agree(expected, dict(expected))
    assert configs_agree(expected, {**expected, "local_results_path": "elsewhere", "torch_threads": 9})  # execution keys
    assert configs_agree(expected, {**expected, "a_removed_key": 1})  # gone from config/default.yaml: not compared
    # console_metrics only changes the console: a run printed with either view, or before the key, is the spec's
    assert configs_agree(expected, {**expected, "console_metrics": "all"})
    assert configs_agree(expected_config(RunSpec("qmix", "smax_2s3z", 1, (("lr", 0.0005), ("console_metrics", "all")))),
                         without(expected, "console_metrics"))
    # made before log_diagnostics and option_target existed: the code then did what their defaults do
    assert configs_agree(expected, without(expected, "log_diagnostics", "option_target", "kl_grad_scale"))
    # made before option_trunk_grad existed, when every DIOMIX loss term trained the trunk: not false
    assert expected["option_trunk_grad"] is False and not configs_agree(expected, without(expected, "option_trunk_grad"))
    for key in ("name", "env", "env_args", "seed"):
        assert not configs_agree(expected, without(expected, key)), key
    for changes in ({"seed": 2}, {"seed": True}, {"name": "vdn"}, {"env": "mpe_spread"}, {"lr": 0.001},
                    {"env_args": {**expected["env_args"], "map_name": "3m"}},
                    {"env_args": without(expected["env_args"], "reward_scale")}):
        assert not configs_agree(expected, {**expected, **changes}), changes
    diagnosed = expected_config(RunSpec("qmix", "smax_2s3z", 1, (("log_diagnostics", True), ("lr", 0.0005))))
    assert not configs_agree(diagnosed, without(diagnosed, "log_diagnostics"))  # old code logged no diagnostics
    for broken in ({}, [1, 2], None, {"name": "qmix", "seed": 1}, without(expected, "env_args")):
        assert not configs_agree(expected, broken), broken


@pytest.mark.parametrize("config_text", ["{}", "[1, 2]", '{"name": "qmix", "seed": 0}', '{"name": "qmix", "seed',
                                         '{"name": "qmix", "env": "mpe_spread", "env_args": [], "seed": 0}'],
                         ids=["empty", "a list", "partial", "truncated", "env_args not a mapping"])
def test_a_completed_record_whose_config_names_no_run_completes_no_spec_and_is_reported_once(tmp_path, capsys,
                                                                                          config_text):
    from sweep import main

    results = tmp_path / "results"
    run_dir = results / "sacred" / "mpe_spread" / "qmix" / "1"
    run_dir.mkdir(parents=True)
    (run_dir / "run.json").write_text('{"status": "COMPLETED"}')
    (run_dir / "config.json").write_text(config_text)
    assert main(["--config=qmix", "--env-config=mpe_spread,mpe_facmac_tag", "--seeds=0-1", "--dry-run",
                 "with", f"local_results_path={results}"]) == 0
    out, err = capsys.readouterr()
    assert "4 runs, 0 already completed, 0 running elsewhere, 4 to run" in out
    assert err.count("not counted: corrupt") == 1 and f"not counted: corrupt {run_dir / 'config.json'}: " in err


def test_retry_bookkeeping_and_eta():
    specs = Grid(["qmix"], ["mpe_spread"], [0, 1, 2, 3]).expand()
    book = RetryBook(specs, max_retries=1, skipped=[specs[3].key])
    assert len(book.pending) == 3 and book.eta_seconds(2) is None
    a = book.start_next(now=0.0)
    b = book.start_next(now=0.0)
    assert book.fail(a.key, "exit status 1") is True        # first failure: back to pending
    book.succeed(b.key, now=100.0)
    assert book.eta_seconds(parallel=2) == pytest.approx(100.0 * 2 / 2)  # 2 left, 100 s each, 2 at a time
    c = book.start_next(now=0.0)
    assert c == specs[2]                                      # the retry goes to the back of the queue
    assert book.fail(c.key, "exit status 2", retryable=False) is False
    again = book.start_next(now=0.0)
    assert again == a and book.attempts[a.key].tries == 2
    assert book.fail(a.key, "exit status 1 again") is False  # 1 + max_retries tries used
    assert book.finished and book.done == [b.key] and book.failed == [c.key, a.key]
    assert book.attempts[a.key].error == "exit status 1 again"
    assert book.progress(2) == "1/3 done, 0 running, 2 failed, 0 pending (1 skipped: completed or running elsewhere) | ETA 0m00s"


def test_sweep_dry_run_plans_without_ray(tmp_path, capsys):
    from sweep import main, slots

    results = tmp_path / "results"
    argv = ["--config=qmix,vdn", "--env-config=mpe_spread", "--seeds=0-1", "--grid", "lr=0.001,0.01", "--dry-run",
            "with", "t_max=500", f"local_results_path={results}"]
    spec = RunSpec("qmix", "mpe_spread", 1, (("local_results_path", str(results)), ("lr", 0.01), ("t_max", 500),
                                             ("torch_threads", 1)), (("lr", 0.01),))
    done = write_record(results, spec)
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "8 runs, 1 already completed, 0 running elsewhere, 7 to run" in out
    assert f"{spec.key}  qmix on mpe_spread seed 1 lr=0.01: completed {done}" in out
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "lerning_rate=1"]) == 2
    assert "qmix on mpe_spread seed 0: unknown config key 'lerning_rate'" in capsys.readouterr().err
    assert slots({"CPU": 16.0, "GPU": 1.0}, cpus=2, gpus=0.25) == 4
    assert slots({"CPU": 16.0}, cpus=3, gpus=0) == 5


def test_live_running_records_hold_their_spec_dead_ones_do_not(tmp_path, capsys):
    from sweep import main

    results = tmp_path / "results"
    argv = ["--config=qmix", "--env-config=mpe_spread", "--seeds=0-2", "--dry-run", "with", "t_max=500",
            f"local_results_path={results}"]
    specs = Grid(["qmix"], ["mpe_spread"], [0, 1, 2], {"local_results_path": str(results), "t_max": 500,
                                                       "torch_threads": 1}).expand()
    live = write_record(results, specs[0], status="RUNNING", run_id=1, heartbeat_age_s=20)
    write_record(results, specs[1], status="RUNNING", run_id=2, heartbeat_age_s=3600)  # SIGKILLed an hour ago
    configs = {s.key: expected_config(s) for s in specs}
    assert find_completed(specs, configs, status="RUNNING") == {specs[0].key: live}
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "3 runs, 0 already completed, 1 running elsewhere, 2 to run" in out
    assert f"{specs[0].key}  qmix on mpe_spread seed 0: running elsewhere {live}" in out
    assert f"{specs[1].key}  qmix on mpe_spread seed 1: to run" in out


def test_archived_runs_count_as_completed_by_config(tmp_path, capsys):
    """A spec whose run is in a run archive is skipped on a machine with no results at all; an
    archived run of another budget is not that spec."""
    from sweep import main

    results, archive = tmp_path / "results", tmp_path / "grid.json"
    argv = ["--config=qmix", "--env-config=mpe_spread", "--seeds=0-2", "--dry-run", "--archive", str(archive),
            "with", "t_max=500", f"local_results_path={results}"]
    specs = [RunSpec("qmix", "mpe_spread", seed, (("local_results_path", str(results)), ("t_max", 500),
                                                  ("torch_threads", 1))) for seed in range(3)]
    configs = {s.key: expected_config(s) for s in specs}
    archived = [ArchivedRun("run0", configs[specs[0].key], {}, ""),
                ArchivedRun("run2", {**configs[specs[2].key], "t_max": 900}, {}, "")]
    assert find_archived(specs, configs, archived) == {specs[0].key: "run0"}
    write_archive(archive, archived)
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "3 runs, 1 already completed, 0 running elsewhere, 2 to run" in out
    assert f"{specs[0].key}  qmix on mpe_spread seed 0: completed in {archive} (run0)" in out
    archive.write_text("[]")
    assert main(argv) == 2
    assert f"sweep error: run archive {archive}: not a run archive" in capsys.readouterr().err


def test_an_archived_run_without_its_env_is_no_specs_and_the_sweep_says_which(tmp_path, capsys):
    """{"name": "vdn", "seed": 1} once counted as vdn seed 1 on every env; now the archive is refused."""
    from sweep import main

    archive = tmp_path / "grid.json"
    entry = {"run": "vdn_seed1", "start_time": "", "config": {"name": "vdn", "seed": 1}, "metrics": {}}
    archive.write_text(json.dumps({"format": "diomix run archive", "version": 1, "runs": [entry]}))
    assert main(["--config=vdn", "--env-config=mpe_spread,mpe_facmac_tag", "--seeds=0-1", "--dry-run",
                 "--archive", str(archive), "with", f"local_results_path={tmp_path / 'results'}"]) == 2
    assert (f"sweep error: run archive {archive}: runs[0] (vdn_seed1): \"config\" must be a run's config: "
            "the config lacks env, env_args") in capsys.readouterr().err


@pytest.mark.parametrize("flag,message", [
    ("--cpus-per-run=0", "--cpus-per-run=0: must be a finite number > 0"),
    ("--cpus-per-run=-1", "--cpus-per-run=-1: must be a finite number > 0"),
    ("--cpus-per-run=nan", "--cpus-per-run=nan: must be a finite number > 0"),
    ("--gpus-per-run=-0.5", "--gpus-per-run=-0.5: must be a finite number >= 0"),
    ("--max-retries=-5", "--max-retries=-5: must be >= 0 (0: never retry)")])
def test_sweep_flags_no_run_can_use_are_refused_with_exit_2(capsys, flag, message):
    from sweep import main as sweep_main

    assert sweep_main(["--config=qmix", "--env-config=mpe_spread", flag, "--dry-run"]) == 2
    assert f"sweep error: {message}" in capsys.readouterr().err


def test_a_grid_larger_than_max_runs_is_refused_naming_the_count_before_planning(capsys):
    import time

    import sweep
    from sweeps.plan import MAX_SEEDS

    started = time.monotonic()
    assert sweep.main(["--config=qmix", "--env-config=mpe_spread", "--seeds=0-1000000", "--dry-run"]) == 2
    assert (f"sweep error: seeds '0-1000000': range '0-1000000' names 1000001 seeds, more than the {MAX_SEEDS} "
            f"a sweep may run (MAX_SEEDS)") in capsys.readouterr().err
    assert sweep.main(["--config=qmix,vdn", "--env-config=mpe_spread", "--seeds=0-5000", "--grid=lr=0.1,0.01",
                       "--dry-run"]) == 2
    assert (f"sweep error: the grid has 20004 runs (2 algs x 1 env configs x 5001 seeds x the --grid values), more "
            f"than MAX_RUNS {sweep.MAX_RUNS}: split it into smaller sweeps") in capsys.readouterr().err
    assert time.monotonic() - started < 10  # refused before any config is built
    assert sweep.grid_runs(sweep.build_grid(*sweep.parse_args(["--config=qmix", "--env-config=mpe_spread",
                                                               "--seeds=0-1"]))) == 2
