"""archive_traces.py on a results folder of two runs with traces at several t_env."""
import json

import pytest

from tools.archive_traces import main
from utils.trace_archive import read_trace_archive

RUN_A = "diomix_smax_3m_seed0_0123456789ab"
RUN_B = "diomix_smax_3m_seed1_ba9876543210"
HEADER = "episode,t,agent,option,action,reward\n"


def trace_text(option):
    """Two steps of two agents, every step under ``option`` (it tells the traces apart)."""
    return HEADER + "".join(f"0,{t},{a},{option},{a + 1},{t / 2}\n" for t in range(2) for a in range(2))


def write_traces(results, run, steps, names=("N", "E", "S")):
    """``run``'s traces at ``steps``, the trace at step s executing option s // 100."""
    folder = results / "option_traces" / run
    folder.mkdir(parents=True, exist_ok=True)
    for step in steps:
        (folder / f"{step}.csv").write_text(trace_text(step // 100))
    (folder / "action_names.json").write_text(json.dumps(list(names)))
    return folder


@pytest.fixture
def results(tmp_path):
    results = tmp_path / "results"
    write_traces(results, RUN_A, [100, 200, 1000])  # 1000 is the last (a number, not text: "200" > "1000")
    write_traces(results, RUN_B, [300])
    (results / "option_traces" / RUN_A / "1000_ep0_option_timeline.png").write_bytes(b"not a trace")
    return results


def archived(path):
    """(run, t_env) -> the option its trace executes."""
    return {(e.run, e.t_env): e.columns["option"][0] for e in read_trace_archive(path)}


def test_last_keeps_each_runs_largest_t_env_with_its_action_names(results, tmp_path, capsys):
    archive = tmp_path / "docs" / "traces.json"
    assert main(["--results", str(results), "--archive", str(archive)]) == 0
    assert archived(archive) == {(RUN_A, 1000): 10, (RUN_B, 300): 3}
    entry = read_trace_archive(archive)[0]
    assert entry.action_names == ["N", "E", "S"] and entry.columns["reward"] == [0.0, 0.0, 0.5, 0.5]
    out = capsys.readouterr().out
    assert f"added {RUN_A} t_env 1000 (1 episodes, 4 rows)" in out and f"added {RUN_B} t_env 300" in out
    assert "now holds 2 traces (held 0)" in out


def test_all_takes_every_t_env_of_the_named_runs(results, tmp_path):
    archive = tmp_path / "traces.json"
    assert main(["--results", str(results), "--archive", str(archive), "--runs", RUN_A, "--steps", "all"]) == 0
    assert archived(archive) == {(RUN_A, 100): 1, (RUN_A, 200): 2, (RUN_A, 1000): 10}


def test_merge_replaces_the_entry_of_the_same_run_and_t_env_and_keeps_the_others(results, tmp_path, capsys):
    archive = tmp_path / "traces.json"
    assert main(["--results", str(results), "--archive", str(archive), "--steps", "all"]) == 0
    # the run's traces are rewritten (a rerun of the run): its archived entries must follow
    (results / "option_traces" / RUN_A / "1000.csv").write_text(trace_text(7))
    (results / "option_traces" / RUN_B / "300.csv").unlink()
    write_traces(results, RUN_B, [400])
    capsys.readouterr()
    assert main(["--results", str(results), "--archive", str(archive)]) == 0
    assert archived(archive) == {(RUN_A, 100): 1, (RUN_A, 200): 2, (RUN_A, 1000): 7, (RUN_B, 300): 3, (RUN_B, 400): 4}
    out = capsys.readouterr().out
    assert f"replaced {RUN_A} t_env 1000" in out and f"added {RUN_B} t_env 400" in out
    assert "now holds 5 traces (held 4)" in out
    assert main(["--results", str(results), "--archive", str(archive), "--runs", RUN_B]) == 0
    assert f"unchanged {RUN_B} t_env 400" in capsys.readouterr().out


def test_the_archive_keeps_the_runs_of_other_results_folders_sorted_by_run(results, tmp_path):
    archive = tmp_path / "traces.json"
    other = tmp_path / "other_results"  # another session's results folder, gone by now
    write_traces(other, "aaa_earlier_run", [50])
    assert main(["--results", str(other), "--archive", str(archive)]) == 0
    assert main(["--results", str(results), "--archive", str(archive), "--runs", RUN_B]) == 0
    assert main(["--results", str(results), "--archive", str(archive), "--runs", RUN_A]) == 0
    assert [(e.run, e.t_env) for e in read_trace_archive(archive)] == [
        ("aaa_earlier_run", 50), (RUN_A, 1000), (RUN_B, 300)]


@pytest.mark.parametrize(("damage", "message"), [
    (lambda folder: (folder / "1000.csv").write_text(trace_text(1).replace("0,1,1,1,2,0.5", "0,1,one,1,2,0.5")),
     "1000.csv, line 5: agent is 'one', expected a non-negative integer"),
    (lambda folder: (folder / "1000.csv").write_text(""), "1000.csv: empty file"),
    (lambda folder: (folder / "1000.csv").write_text("episode,t,agent\n0,0,0\n"), "1000.csv, line 1: header"),
    (lambda folder: (folder / "1000.csv").write_text(trace_text(1) + "0,2,0\n"), "1000.csv, line 6: 3 cells"),
    (lambda folder: (folder / "action_names.json").unlink(), "action_names.json: missing"),
    (lambda folder: (folder / "action_names.json").write_text("{"), "action_names.json: cannot read it as JSON"),
    (lambda folder: (folder / "action_names.json").write_text('["N"]'), "1 names, but"),
])
def test_a_malformed_trace_is_an_error_and_leaves_the_archive_untouched(results, tmp_path, capsys, damage, message):
    archive = tmp_path / "traces.json"
    assert main(["--results", str(results), "--archive", str(archive), "--runs", RUN_B]) == 0
    before = archive.read_bytes()
    damage(results / "option_traces" / RUN_A)
    capsys.readouterr()
    assert main(["--results", str(results), "--archive", str(archive)]) == 1
    err = capsys.readouterr().err
    assert message in err and str(results / "option_traces" / RUN_A) in err and "Traceback" not in err
    assert archive.read_bytes() == before


def test_a_broken_archive_is_an_error_and_is_not_overwritten(results, tmp_path, capsys):
    archive = tmp_path / "traces.json"
    archive.write_text('{"format": "diomix option trace archive", "version": 1, "traces": [{"run": ""}]}')
    assert main(["--results", str(results), "--archive", str(archive)]) == 1
    assert f"trace archive {archive}: traces[0]" in capsys.readouterr().err
    assert archive.read_text().endswith('[{"run": ""}]}')


def test_unknown_runs_and_empty_results_are_errors(results, tmp_path, capsys):
    archive = tmp_path / "traces.json"
    assert main(["--results", str(results), "--archive", str(archive), "--runs", f"{RUN_A},nope"]) == 1
    err = capsys.readouterr().err
    assert "no traces of nope" in err and RUN_A in err and RUN_B in err
    assert main(["--results", str(tmp_path / "empty"), "--archive", str(archive)]) == 1
    assert "no traces under" in capsys.readouterr().err
    (results / "option_traces" / "crashed_run").mkdir()
    assert main(["--results", str(results), "--archive", str(archive), "--runs", "crashed_run"]) == 1
    assert "crashed_run: no <t_env>.csv traces" in capsys.readouterr().err
    assert not archive.exists()
    # unnamed, a run without traces is skipped with a note
    assert main(["--results", str(results), "--archive", str(archive)]) == 0
    assert "crashed_run: no <t_env>.csv traces, skipped" in capsys.readouterr().err
    assert set(archived(archive)) == {(RUN_A, 1000), (RUN_B, 300)}
