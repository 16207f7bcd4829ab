"""collect.py on a fixture results tree with known numbers."""
import csv
import json
import shutil
from datetime import timedelta

import pytest

from runs.records import utc_now
from tools.collect import main

SMAX_ARGS = {"map_name": "3m", "reward_scale": 10.0}


def write_run(results, run_id, name, env, seed, returns, won=None, status="COMPLETED", env_args=None,
              start="2026-01-01T00:00:00", heartbeat=None, **config):
    """One sacred record: test_return_mean (and test_won_mean) logged at 100, 200, ..."""
    env_args = env_args if env_args is not None else {}
    label = f"{env}_{env_args['map_name']}" if "map_name" in env_args else env
    run_dir = results / "sacred" / label / name / str(run_id)
    run_dir.mkdir(parents=True)
    steps = [100 * (i + 1) for i in range(len(returns))]
    metrics = {"test_return_mean": {"steps": steps, "values": returns, "timestamps": [""] * len(steps)}}
    if won is not None:
        metrics["test_won_mean"] = {"steps": steps, "values": won, "timestamps": [""] * len(steps)}
    full = {"name": name, "env": env, "env_args": env_args, "seed": seed, "t_max": 300, "evaluate": False,
            "local_results_path": str(results), **config}
    (run_dir / "config.json").write_text(json.dumps(full))
    (run_dir / "metrics.json").write_text(json.dumps(metrics))
    (run_dir / "run.json").write_text(json.dumps({"status": status, "start_time": start, "heartbeat": heartbeat}))
    (run_dir / "info.json").write_text("{}")


@pytest.fixture
def results(tmp_path):
    results = tmp_path / "results"
    for seed, final in enumerate([1.0, 2.0, 3.0, 4.0, 5.0]):  # final returns 1..5: median 3, p25 2, p75 4
        write_run(results, seed + 1, "qmix", "smax", seed, [0.0, 0.5, final], won=[0.0, 0.0, final / 10],
                  env_args=SMAX_ARGS)
    write_run(results, 6, "qmix", "smax", 0, [9.0, 9.0, 9.0], status="FAILED", env_args=SMAX_ARGS)
    write_run(results, 7, "qmix", "smax", 1, [0.0, 0.0, 0.0], env_args=SMAX_ARGS, evaluate=True)
    for seed in (0, 1):
        write_run(results, seed + 1, "vdn", "mpe_spread", seed, [-50.0, -30.0 - seed * 10])
    # The figure 6c ablation: one diomix group whose beta_lambda differs; seed 0 of beta 0 twice.
    write_run(results, 1, "diomix", "smax", 0, [0.0, 1.0], env_args=SMAX_ARGS, beta_lambda=0.0)
    write_run(results, 2, "diomix", "smax", 0, [0.0, 7.0], env_args=SMAX_ARGS, beta_lambda=0.0, start="2026-02-01")
    write_run(results, 3, "diomix", "smax", 0, [0.0, 2.0], env_args=SMAX_ARGS, beta_lambda=0.01)
    return results


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_tidy_csv_and_summary(results, tmp_path, capsys):
    out = tmp_path / "collected"
    assert main(["--results", str(results), "--out", str(out)]) == 0
    rows = read(out / "runs.csv")
    assert list(rows[0])[:8] == ["alg", "env", "map", "seed", "t_env", "metric", "value", "run"]
    assert list(rows[0])[8:] == ["beta_lambda"]  # the only key that differs within an (alg, env, map)
    qmix = [r for r in rows if r["alg"] == "qmix"]
    assert len(qmix) == 5 * 3 * 2  # 5 completed seeds x 3 steps x 2 metrics; failed and evaluate runs left out
    assert {(r["env"], r["map"]) for r in qmix} == {("smax", "3m")}
    assert {(r["env"], r["map"]) for r in rows if r["alg"] == "vdn"} == {("mpe_spread", "")}
    first = next(r for r in qmix if r["seed"] == "2" and r["metric"] == "test_return_mean" and r["t_env"] == "300")
    assert float(first["value"]) == 3.0 and first["run"] == "smax_3m/qmix/3"

    summary = {(r["alg"], r["beta_lambda"]): r for r in read(out / "summary.csv")}
    q = summary[("qmix", "")]
    assert q["seeds"] == "5" and q["t_env"] == "300"
    assert [float(q[f"test_return_{s}"]) for s in ("median", "p25", "p75")] == [3.0, 2.0, 4.0]
    assert [float(q[f"test_won_{s}"]) for s in ("median", "p25", "p75")] == pytest.approx([0.3, 0.2, 0.4])
    v = summary[("vdn", "")]
    assert float(v["test_return_median"]) == -35.0 and float(v["test_return_p25"]) == -37.5
    assert v["test_won_median"] == ""  # MPE logs no win rate
    # The newer of the two beta_lambda=0 seed-0 records replaces the older one.
    assert float(summary[("diomix", "0.0")]["test_return_median"]) == 7.0
    assert float(summary[("diomix", "0.01")]["test_return_median"]) == 2.0
    printed = capsys.readouterr().out
    assert "test_return_median" in printed and "3.000" in printed and "runs.csv" in printed
    table = (out / "summary.md").read_text().splitlines()
    assert table[0] == "| task | alg | beta_lambda | seeds | test_return | test_won |"
    assert "| 3m | qmix |  | 5 | 3.0 [2.0, 4.0] | 0.30 [0.20, 0.40] |" in table
    assert "| mpe_spread | vdn |  | 2 | -35.0 [-37.5, -32.5] | - |" in table


def test_keys_adds_columns_and_default_out(results):
    assert main(["--results", str(results), "--keys", "t_max,env_args.reward_scale"]) == 0
    rows = read(results / "collected" / "runs.csv")
    assert list(rows[0])[8:] == ["beta_lambda", "env_args.reward_scale", "t_max"]
    assert {r["env_args.reward_scale"] for r in rows if r["alg"] == "qmix"} == {"10.0"}
    assert {r["t_max"] for r in rows} == {"300"}


def test_no_runs_is_an_error(tmp_path, capsys):
    assert main(["--results", str(tmp_path)]) == 1
    assert "no completed runs" in capsys.readouterr().err


def test_last_phases_and_extra_metrics(results, tmp_path):
    out = tmp_path / "collected"
    assert main(["--results", str(results), "--out", str(out), "--last", "2", "--metrics", "ret=test_return_mean"]) == 0
    summary = {(r["alg"], r["beta_lambda"]): r for r in read(out / "summary.csv")}
    q = summary[("qmix", "")]
    # seed s's last two returns are 0.5 and s + 1: means 0.75, 1.25, ..., 2.75
    assert [float(q[f"test_return_{s}"]) for s in ("median", "p25", "p75")] == [1.75, 1.25, 2.25]
    assert float(q["ret_median"]) == 1.75
    # won: 0 and (s + 1) / 10
    assert float(q["test_won_median"]) == pytest.approx(0.15)
    assert main(["--results", str(results), "--out", str(out), "--metrics", "test_option_duration_mean"]) == 0
    row = read(out / "summary.csv")[0]
    assert "option_duration_median" in row and row["option_duration_median"] == ""
    assert main(["--results", str(results), "--last", "0"]) == 2


def test_dead_running_records_are_told_from_live_ones(results, capsys):
    beat = lambda age_s: (utc_now() - timedelta(seconds=age_s)).isoformat()  # noqa: E731
    write_run(results, 8, "qmix", "smax", 2, [0.0], status="RUNNING", env_args=SMAX_ARGS, heartbeat=beat(15))
    write_run(results, 9, "qmix", "smax", 3, [0.0], status="RUNNING", env_args=SMAX_ARGS, heartbeat=beat(7200))
    assert main(["--results", str(results)]) == 0
    err = capsys.readouterr().err
    assert "not counted: 1 DEAD (RUNNING, but no heartbeat for over 5 min: killed): smax_3m/qmix/9" in err
    assert "not counted: 1 RUNNING (live)" in err and "not counted: 1 FAILED" in err
    assert main(["--results", str(results), "--dead-after", "180"]) == 0
    assert "not counted: 2 RUNNING (live)" in capsys.readouterr().err


def test_a_resumed_run_is_collected_whole(tmp_path):
    """Killed at 350 after a checkpoint at 200, resumed twice: one curve from 100 to 500."""
    from tools.collect import read_records

    results = tmp_path / "results"
    write_run(results, 1, "qmix", "mpe_spread", 0, [1.0, 2.0, 3.0], status="RUNNING", heartbeat="2026-01-01T00:01:00")
    write_run(results, 2, "qmix", "mpe_spread", 1, [7.0, 7.0], status="FAILED")  # another run between
    write_run(results, 3, "qmix", "mpe_spread", 0, [0.0, 0.0, 4.0], status="INTERRUPTED")
    write_run(results, 4, "qmix", "mpe_spread", 0, [0.0, 0.0, 0.0, 9.0, 5.0])
    runs = results / "sacred" / "mpe_spread" / "qmix"
    infos = {1: {"token": "tok"}, 2: {"token": "other"}, 3: {"token": "tok", "resumed_from": f"{results}/models/tok/200"},
             4: {"token": "tok", "resumed_from": f"{results}/models/tok/300"}}
    for run_id, info in infos.items():
        (runs / str(run_id) / "info.json").write_text(json.dumps(info))
    (record,) = [r for r in read_records(results)[0] if r.config["seed"] == 0]
    assert record.metrics["test_return_mean"] == {"steps": [100, 200, 300, 400, 500], "values": [1.0, 2.0, 4.0, 9.0, 5.0]}


def test_an_archive_carries_runs_across_machines_that_lose_their_results(tmp_path, capsys):
    """Two machines, each with one run in sacred/smax_3m/qmix/1 (seeds 0 and 1): collected into one
    archive, both count and stay two runs (named by token, not by the colliding sacred dir), and
    the summary comes from the archive alone once both results folders are gone."""
    archive = tmp_path / "docs" / "grid.json"
    for seed, final in [(0, 2.0), (1, 4.0)]:
        machine = tmp_path / f"machine{seed}"
        write_run(machine, 1, "qmix", "smax", seed, [0.0, final], won=[0.0, final / 10], env_args=SMAX_ARGS)
        (machine / "sacred" / "smax_3m" / "qmix" / "1" / "info.json").write_text(
            json.dumps({"token": f"qmix_smax_3m_seed{seed}_abc"}))
        assert main(["--results", str(machine), "--out", str(machine / "collected"), "--archive", str(archive)]) == 0
    assert f"archive {archive} now holds 2 runs (held 1)" in capsys.readouterr().out
    out = tmp_path / "from_archive"
    assert main(["--results", str(tmp_path / "gone"), "--out", str(out), "--archive", str(archive)]) == 0
    rows = read(out / "runs.csv")
    assert {r["run"] for r in rows} == {"qmix_smax_3m_seed0_abc", "qmix_smax_3m_seed1_abc"}
    (summary,) = read(out / "summary.csv")
    assert summary["seeds"] == "2" and float(summary["test_return_median"]) == 3.0
    assert float(summary["test_won_p75"]) == pytest.approx(0.35)
    # A newer record of seed 1 (a rerun) replaces the archived one, in the summary and the archive.
    rerun = tmp_path / "machine2"
    write_run(rerun, 1, "qmix", "smax", 1, [0.0, 8.0], env_args=SMAX_ARGS, start="2026-03-01T00:00:00")
    assert main(["--results", str(rerun), "--out", str(out), "--archive", str(archive)]) == 0
    (summary,) = read(out / "summary.csv")
    assert summary["seeds"] == "2" and float(summary["test_return_median"]) == 5.0
    assert len(json.loads(archive.read_text())["runs"]) == 2


def test_envs_picks_the_runs_of_one_figure_and_keeps_the_archive(results, tmp_path, capsys):
    """One results folder, two figures: --envs collects (and archives) only the runs of its envs;
    the archive's runs of other envs stay."""
    archive = tmp_path / "fig3.json"
    out = tmp_path / "fig3"
    assert main(["--results", str(results), "--out", str(out), "--archive", str(archive), "--envs", "mpe_spread"]) == 0
    assert {(r["alg"], r["env"]) for r in read(out / "runs.csv")} == {("vdn", "mpe_spread")}
    assert len(json.loads(archive.read_text())["runs"]) == 2
    assert main(["--results", str(results), "--out", str(out), "--archive", str(archive), "--envs", "smax_3m"]) == 0
    assert {(r["alg"], r["env"]) for r in read(out / "runs.csv")} == {
        ("qmix", "smax"), ("diomix", "smax"), ("vdn", "mpe_spread")}
    assert main(["--results", str(results), "--out", str(out), "--envs", "smax_2s3z"]) == 1
    assert "no completed runs under" in capsys.readouterr().err


def test_a_key_added_after_some_runs_makes_no_variant(tmp_path):
    """Seeds 0-1 ran before ``new_key`` existed, seed 2 after: one group of 3 seeds, no column.
    A key whose present values differ still splits, the runs without it apart."""
    results = tmp_path / "results"
    for seed in (0, 1):
        write_run(results, seed + 1, "qmix", "smax", seed, [float(seed)], env_args=SMAX_ARGS)
    write_run(results, 3, "qmix", "smax", 2, [2.0], env_args=SMAX_ARGS, new_key=False)
    out = tmp_path / "out"
    assert main(["--results", str(results), "--out", str(out)]) == 0
    (summary,) = read(out / "summary.csv")
    assert summary["seeds"] == "3" and "new_key" not in summary
    write_run(results, 4, "qmix", "smax", 3, [3.0], env_args=SMAX_ARGS, new_key=True)
    assert main(["--results", str(results), "--out", str(out)]) == 0
    assert sorted((r["new_key"], r["seeds"]) for r in read(out / "summary.csv")) == [("", "2"), ("false", "1"),
                                                                                     ("true", "1")]


def test_a_run_continued_to_a_larger_t_max_counts_once(tmp_path):
    """A run finished at t_max 300 (archived), then continued to 600 under the same token: the
    summary and the archive hold the continued run only, with no t_max column."""
    results, archive, out = tmp_path / "results", tmp_path / "grid.json", tmp_path / "out"
    write_run(results, 1, "qmix", "smax", 0, [0.0, 1.0, 2.0], env_args=SMAX_ARGS)
    token = json.dumps({"token": "qmix_smax_3m_seed0_abc"})
    (results / "sacred" / "smax_3m" / "qmix" / "1" / "info.json").write_text(token)
    assert main(["--results", str(results), "--out", str(out), "--archive", str(archive)]) == 0
    write_run(results, 2, "qmix", "smax", 0, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0], env_args=SMAX_ARGS,
              start="2026-02-01T00:00:00", t_max=600)
    (results / "sacred" / "smax_3m" / "qmix" / "2" / "info.json").write_text(token)
    assert main(["--results", str(results), "--out", str(out), "--archive", str(archive)]) == 0
    (summary,) = read(out / "summary.csv")
    assert summary["t_env"] == "600" and float(summary["test_return_median"]) == 5.0 and "t_max" not in summary
    (entry,) = json.loads(archive.read_text())["runs"]
    assert entry["config"]["t_max"] == 600


def test_where_keeps_one_budget(results, tmp_path, capsys):
    write_run(results, 8, "qmix", "smax", 0, [0.0, 9.0], env_args=SMAX_ARGS, t_max=200)
    out = tmp_path / "out"
    assert main(["--results", str(results), "--out", str(out), "--where", "t_max=200", "--envs", "smax_3m"]) == 0
    assert {(r["alg"], r["run"]) for r in read(out / "runs.csv")} == {("qmix", "smax_3m/qmix/8")}
    assert main(["--results", str(results), "--out", str(out), "--where", "env_args.map_name=3m",
                 "--where", "beta_lambda=0.01"]) == 0
    assert {r["run"] for r in read(out / "runs.csv")} == {"smax_3m/diomix/3"}
    assert main(["--results", str(results), "--out", str(out), "--where", "t_max=7"]) == 1
    assert "with t_max=7" in capsys.readouterr().err
    assert main(["--results", str(results), "--out", str(out), "--where", "t_max"]) == 2
    assert "--where: override 't_max' is not of the form key=value" in capsys.readouterr().err


def test_a_broken_archive_exits_2_and_is_left_as_it_is(results, tmp_path, capsys):
    archive = tmp_path / "grid.json"
    archive.write_text('{"format": "something else"}')
    assert main(["--results", str(results), "--archive", str(archive)]) == 2
    assert f"run archive {archive}: not a run archive" in capsys.readouterr().err
    assert archive.read_text() == '{"format": "something else"}'


def resumed_run(results, predecessor_metrics):
    """seed 0 of qmix on mpe_spread: record 1 killed after a checkpoint at 200 (its metrics.json
    ``predecessor_metrics``, None: the record is gone), record 2 resumed from it; and seed 1, whole."""
    write_run(results, 1, "qmix", "mpe_spread", 0, [1.0, 2.0, 3.0], status="INTERRUPTED")
    write_run(results, 2, "qmix", "mpe_spread", 0, [0.0, 0.0, 4.0, 5.0])
    write_run(results, 3, "qmix", "mpe_spread", 1, [1.0, 2.0, 3.0, 4.0])
    runs = results / "sacred" / "mpe_spread" / "qmix"
    (runs / "1" / "info.json").write_text(json.dumps({"token": "tok"}))
    (runs / "2" / "info.json").write_text(json.dumps({"token": "tok", "resumed_from": f"{results}/models/tok/200"}))
    if predecessor_metrics is None:
        shutil.rmtree(runs / "1")
    else:
        (runs / "1" / "metrics.json").write_text(predecessor_metrics)
    return runs


@pytest.mark.parametrize(("predecessor", "why"), [
    ('{"test_return_mean": {"steps": [100, 200], "val', "1/metrics.json: cannot read it as JSON"),
    ('{"test_return_mean": {"steps": [100, 200, 300], "values": [1.0]}}',
     "1/metrics.json: metric 'test_return_mean' needs \"steps\" and \"values\" lists of one length"),
    (None, "holds no earlier record of token tok: what the run logged up to t_env 200 is lost"),
], ids=["truncated", "length mismatch", "gone"])
def test_a_resumed_run_whose_predecessor_is_corrupt_is_not_counted_nor_archived(tmp_path, capsys, predecessor, why):
    """Its curve would start at the checkpoint: the run is named as corrupt, and neither the tables
    nor the archive hold a shorter curve of it."""
    results, out, archive = tmp_path / "results", tmp_path / "out", tmp_path / "grid.json"
    resumed_run(results, predecessor)
    assert main(["--results", str(results), "--out", str(out), "--archive", str(archive)]) == 0
    err = capsys.readouterr().err
    assert "not counted: corrupt mpe_spread/qmix/2: " in err and why in err
    assert {r["seed"] for r in read(out / "runs.csv")} == {"1"}
    assert [e["config"]["seed"] for e in json.loads(archive.read_text())["runs"]] == [1]


@pytest.mark.parametrize(("metrics", "why"), [
    ({"test_return_mean": {"steps": [1, 2, 3], "values": [1]}},
     "metric 'test_return_mean' needs \"steps\" and \"values\" lists of one length (steps: 3, values: 1)"),
    ({"test_return_mean": {"steps": [1, 2], "values": [1.0, "NaN"]}},
     "metric 'test_return_mean' needs numeric values: values[1] is str \"NaN\""),
    ({"test_return_mean": {"steps": ["100"], "values": [1.0]}},
     "metric 'test_return_mean' needs integer steps: steps[0] is str \"100\""),
    ({"test_return_mean": {"steps": [1]}}, "metric 'test_return_mean' needs \"steps\" and \"values\" lists of one length"),
    ([1, 2], "the metrics are list [1, 2], not a mapping"),
    ('{"test_return_mean": {"steps": [1', "cannot read it as JSON"),
], ids=["length mismatch", "string NaN", "string step", "no values", "a list", "truncated"])
def test_a_record_whose_metrics_are_not_whole_curves_is_not_counted(tmp_path, capsys, metrics, why):
    results, out = tmp_path / "results", tmp_path / "out"
    write_run(results, 1, "qmix", "mpe_spread", 0, [1.0, 2.0])
    write_run(results, 2, "qmix", "mpe_spread", 1, [1.0, float("nan")])  # a diverged run's NaN is a number
    bad = results / "sacred" / "mpe_spread" / "qmix" / "1" / "metrics.json"
    bad.write_text(metrics if isinstance(metrics, str) else json.dumps(metrics))
    assert main(["--results", str(results), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"not counted: corrupt mpe_spread/qmix/1: {bad}: {why}" in err
    assert {r["run"] for r in read(out / "runs.csv")} == {"mpe_spread/qmix/2"}
    assert main(["--results", str(results), "--out", str(out), "--envs", "mpe_spread", "--where", "seed=0"]) == 1


@pytest.mark.parametrize("config", ["{}", "[1, 2]", '{"name": "qmix", "seed": 0}'], ids=["empty", "a list", "partial"])
def test_a_completed_record_whose_config_names_no_run_is_not_counted(tmp_path, capsys, config):
    results = tmp_path / "results"
    write_run(results, 1, "qmix", "mpe_spread", 0, [1.0, 2.0])
    write_run(results, 2, "qmix", "mpe_spread", 1, [1.0, 3.0])
    (results / "sacred" / "mpe_spread" / "qmix" / "1" / "config.json").write_text(config)
    assert main(["--results", str(results), "--out", str(tmp_path / "out")]) == 0
    assert "not counted: corrupt mpe_spread/qmix/1: " in capsys.readouterr().err
    assert {r["run"] for r in read(tmp_path / "out" / "runs.csv")} == {"mpe_spread/qmix/2"}


def test_an_archive_with_values_that_are_not_numbers_is_refused_and_left_as_it_is(results, tmp_path, capsys):
    archive = tmp_path / "grid.json"
    config = {"name": "qmix", "env": "mpe_spread", "env_args": {}, "seed": 0}
    entry = {"run": "x", "start_time": "", "config": config,
             "metrics": {"test_return_mean": {"steps": [1, 2], "values": ["a", "b"]}}}
    text = json.dumps({"format": "diomix run archive", "version": 1, "runs": [entry]})
    archive.write_text(text)
    assert main(["--results", str(results), "--archive", str(archive)]) == 2
    assert (f"run archive {archive}: runs[0] (x): metric 'test_return_mean' needs numeric values: values[0] is str"
            in capsys.readouterr().err)
    assert archive.read_text() == text
