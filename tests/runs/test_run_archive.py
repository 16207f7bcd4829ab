"""The run archive: a round trip, only test metrics and diagnostics kept, atomic rewrite, clear errors."""
import json

import pytest

from runs.archive import ArchiveError, ArchivedRun, read_archive, write_archive

IDENTITY = {"name": "qmix", "env": "smax", "env_args": {"map_name": "3m"}, "seed": 0}


def a_run(token="qmix_smax_3m_seed0_0123456789ab", seed=0):
    metrics = {"test_return_mean": {"steps": [100, 200], "values": [1.5, float("nan")]},
               "loss": {"steps": [50], "values": [0.3]}, "diag_mixer_slope": {"steps": [50], "values": [1e-6]}}
    return ArchivedRun(token, {**IDENTITY, "seed": seed, "lr": 0.0005}, metrics, "2026-12-18T11:00:00")


def test_round_trip_keeps_configs_and_only_test_and_diagnostic_metrics_one_line_per_run(tmp_path):
    path = tmp_path / "docs" / "grid.json"
    assert read_archive(path) == []
    write_archive(path, [a_run("b_run", 1), a_run("a_run", 0)])
    runs = read_archive(path)
    assert [r.run for r in runs] == ["a_run", "b_run"]
    assert runs[1].config == {**IDENTITY, "seed": 1, "lr": 0.0005} and runs[1].start_time == "2026-12-18T11:00:00"
    # training metrics stay out of the archive; the diagnostics of log_diagnostics go in
    assert list(runs[0].metrics) == ["diag_mixer_slope", "test_return_mean"]
    steps, values = runs[0].metrics["test_return_mean"]["steps"], runs[0].metrics["test_return_mean"]["values"]
    assert steps == [100, 200] and values[0] == 1.5 and values[1] != values[1]  # NaN survives
    lines = path.read_text().splitlines()
    assert len(lines) == 4 and lines[1].startswith('{"config"')  # header, one line per run, closing line
    assert [p.name for p in path.parent.iterdir()] == ["grid.json"]  # no temporary file left


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "cannot read it as JSON"),
    ('{"runs": []}', "not a run archive"),
    ('{"format": "diomix run archive", "version": 9, "runs": []}', "version 9, this code reads version 1"),
    ('{"format": "diomix run archive", "version": 1, "runs": {}}', '"runs" must be a list'),
    ('{"format": "diomix run archive", "version": 1, "runs": [{"run": "x", "start_time": "", "metrics": {},'
     ' "config": {"name": "qmix"}}]}', "runs[0] (x): \"config\" must be a run's config"),
    ('{"format": "diomix run archive", "version": 1, "runs": [{"run": "x", "start_time": "", "config":'
     ' {"name": "qmix", "env": "smax", "env_args": {}, "seed": 0},'
     ' "metrics": {"test_return_mean": {"steps": [1, 2], "values": [0.5]}}}]}',
     "metric 'test_return_mean' needs \"steps\" and \"values\" lists of one length"),
])
def test_a_broken_archive_is_refused_naming_the_file(tmp_path, text, message):
    path = tmp_path / "grid.json"
    path.write_text(text)
    with pytest.raises(ArchiveError) as err:
        read_archive(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_the_written_file_is_plain_json(tmp_path):
    path = write_archive(tmp_path / "grid.json", [a_run()])
    data = json.loads(path.read_text())
    assert data["format"] == "diomix run archive" and data["version"] == 1 and len(data["runs"]) == 1


def archive_text(config=None, metrics=None):
    entry = {"run": "vdn_mpe_spread_seed1_abc", "start_time": "", "config": IDENTITY if config is None else config,
             "metrics": metrics or {}}
    return json.dumps({"format": "diomix run archive", "version": 1, "runs": [entry]})


@pytest.mark.parametrize(("text", "message"), [
    (archive_text({"name": "vdn", "seed": 1}), "lacks env, env_args"),
    (archive_text({**IDENTITY, "env_args": ["3m"]}), "env_args = ['3m'] is not dict"),
    (archive_text({**IDENTITY, "seed": "1"}), "seed = '1' is not int"),
    (archive_text({**IDENTITY, "seed": True}), "seed = True is not int"),
    (archive_text(metrics={"test_return_mean": {"steps": [1, 2, 3], "values": [1.0]}}),
     "metric 'test_return_mean' needs \"steps\" and \"values\" lists of one length (steps: 3, values: 1)"),
    (archive_text(metrics={"test_return_mean": {"steps": [1, 2], "values": [1.0, "NaN"]}}),
     "metric 'test_return_mean' needs numeric values: values[1] is str \"NaN\""),
    (archive_text(metrics={"test_return_mean": {"steps": [1, 2], "values": [1.0, None]}}),
     "needs numeric values: values[1] is NoneType null"),
    (archive_text(metrics={"test_return_mean": {"steps": [1, 2.5], "values": [1.0, 2.0]}}),
     "needs integer steps: steps[1] is float 2.5"),
], ids=["partial config", "env_args not a mapping", "seed a string", "seed a bool", "length mismatch", "string NaN",
        "null value", "float step"])
def test_an_entry_that_names_no_run_or_holds_a_curve_that_is_not_whole_is_refused(tmp_path, text, message):
    path = tmp_path / "grid.json"
    path.write_text(text)
    with pytest.raises(ArchiveError) as err:
        read_archive(path)
    assert f"run archive {path}: runs[0] (vdn_mpe_spread_seed1_abc): " in str(err.value) and message in str(err.value)


def test_nan_and_inf_values_and_int_values_are_numbers(tmp_path):
    path = tmp_path / "grid.json"
    path.write_text(archive_text(metrics={"test_return_mean": {"steps": [1, 2, 3], "values": [float("nan"), float("inf"), 2]}}))
    (run,) = read_archive(path)
    assert run.metrics["test_return_mean"]["values"][2] == 2


def test_every_committed_run_archive_reads():
    """The runs archived by older code name their runs and hold whole curves (docs/results/*.json,
    the option traces' archives aside)."""
    from pathlib import Path

    from runs.archive import FORMAT

    files = sorted((Path(__file__).resolve().parents[2] / "docs" / "results").glob("*.json"))
    archives = [p for p in files if json.loads(p.read_text()).get("format") == FORMAT]
    assert len(archives) >= 2
    for path in archives:
        assert read_archive(path), path


def test_the_test_phases_keep_their_timestamps_and_bad_ones_are_refused(tmp_path):
    run = a_run()
    stamps = ["2026-12-18T11:01:00.5", "2026-12-18T11:02:00"]
    run.metrics["test_return_mean"]["timestamps"] = stamps
    run.metrics["test_won_mean"] = {"steps": [100, 200], "values": [0.1, 0.2], "timestamps": stamps}
    path = write_archive(tmp_path / "grid.json", [run])
    kept = read_archive(path)[0].metrics
    assert kept["test_return_mean"]["timestamps"] == stamps  # DATED_METRIC dates every phase
    assert "timestamps" not in kept["test_won_mean"]  # one dated series is enough
    data = json.loads(path.read_text())
    data["runs"][0]["metrics"]["test_return_mean"]["timestamps"] = ["2026-12-18T11:01:00", "yesterday"]
    path.write_text(json.dumps(data))
    with pytest.raises(ArchiveError, match=r"timestamps\[1\] is 'yesterday'"):
        read_archive(path)
    data["runs"][0]["metrics"]["test_return_mean"]["timestamps"] = stamps[:1]
    path.write_text(json.dumps(data))
    with pytest.raises(ArchiveError, match="one string per step"):
        read_archive(path)
