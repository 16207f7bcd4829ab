"""The trace archive: a round trip, sorted one-line entries, atomic rewrite, one clear error per defect;
the strict reader of the trace CSVs and action names a test phase writes."""
import json

import pytest

from utils.trace_archive import (TRACE_COLUMNS, TraceArchiveError, TraceEntry, TraceFileError, read_action_names,
                                 read_trace_archive, read_trace_csv, write_trace_archive)

TOKEN = "diomix_smax_3m_seed0_0123456789ab"


def an_entry(run=TOKEN, t_env=100, reward=0.5):
    """Two steps of two agents."""
    columns = {"episode": [0, 0, 0, 0], "t": [0, 0, 1, 1], "agent": [0, 1, 0, 1], "option": [0, 2, 0, 1],
               "action": [1, 3, 1, 0], "reward": [0.0, 0.0, reward, reward]}
    return TraceEntry(run, t_env, ["N", "E", "S", "W"], columns)


def test_the_trace_columns_are_those_the_test_phase_writes():
    from controllers.option_analytics import TRACE_COLUMNS as WRITTEN
    assert TRACE_COLUMNS == WRITTEN


def test_round_trip_sorted_by_run_and_t_env_one_line_per_entry(tmp_path):
    path = tmp_path / "docs" / "traces.json"
    assert read_trace_archive(path) == []
    entries = [an_entry("b", 100), an_entry("a", 1000), an_entry("a", 200, reward=-1.25)]
    write_trace_archive(path, entries)
    read = read_trace_archive(path)
    # t_env sorts as a number (200 before 1000), not as text
    assert [(e.run, e.t_env) for e in read] == [("a", 200), ("a", 1000), ("b", 100)]
    assert read[0] == an_entry("a", 200, reward=-1.25)
    assert read[0].rows()[2] == {"episode": 0, "t": 1, "agent": 0, "option": 0, "action": 1, "reward": -1.25}
    lines = path.read_text().splitlines()
    assert len(lines) == 5 and json.loads(lines[1].rstrip(","))["t_env"] == 200  # header, 3 entries, closing line
    data = json.loads(path.read_text())
    assert data["format"] == "diomix option trace archive" and data["version"] == 1
    assert list(data["traces"][0]["columns"]) == list(TRACE_COLUMNS)
    assert [p.name for p in path.parent.iterdir()] == ["traces.json"]  # no temporary file left


def test_a_refused_write_leaves_the_previous_archive(tmp_path):
    path = write_trace_archive(tmp_path / "traces.json", [an_entry()])
    before = path.read_bytes()
    broken = an_entry(t_env=200)
    broken.columns["agent"][1] = -1
    with pytest.raises(TraceArchiveError, match=r"agent\[1\] is -1"):
        write_trace_archive(path, [an_entry(), broken])
    assert path.read_bytes() == before


def entry_text(**changes):
    """An archive of one entry with ``changes`` applied (a value of None deletes the key; a key
    ``columns.NAME`` changes one column)."""
    entry = {"run": TOKEN, "t_env": 100, "action_names": ["N", "E", "S", "W"], "columns": dict(an_entry().columns)}
    for key, value in changes.items():
        target, name = (entry["columns"], key.split(".")[1]) if key.startswith("columns.") else (entry, key)
        if value is None:
            del target[name]
        else:
            target[name] = value
    return json.dumps({"format": "diomix option trace archive", "version": 1, "traces": [entry]})


HEADER = '{"format": "diomix option trace archive", "version": 1, '


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "cannot read it as JSON"),
    ('{"traces": []}', "not a trace archive"),
    ('{"format": "diomix option trace archive", "version": 2, "traces": []}', "version 2, this code reads version 1"),
    (HEADER + '"traces": {}}', '"traces" must be a list'),
    (HEADER + '"traces": [3]}', "traces[0] is not an object"),
    (entry_text(run=""), 'traces[0]: "run" must be a non-empty string'),
    (entry_text(t_env="100"), f"traces[0] ({TOKEN}): \"t_env\" must be a non-negative integer, got '100'"),
    (entry_text(t_env=-5), '"t_env" must be a non-negative integer, got -5'),
    (entry_text(action_names=["N", 1]), f"traces[0] ({TOKEN}, t_env 100): \"action_names\" must be a list of strings"),
    (entry_text(action_names=["N", "E"]), "2 action names, but the trace takes action 3"),
    (entry_text(columns=[]), '"columns" must be an object'),
    (entry_text(**{"columns.reward": None}), "column 'reward' is missing or not a list"),
    (entry_text(**{"columns.option": 0}), "column 'option' is missing or not a list"),
    (entry_text(**{"columns.extra": [1, 2, 3, 4]}), "unexpected columns ['extra']"),
    (entry_text(**{"columns.t": [0, 0, 1]}), "columns of different lengths"),
    (entry_text(**{c: [] for c in (f"columns.{c}" for c in TRACE_COLUMNS)}), "the columns hold no rows"),
    (entry_text(**{"columns.agent": [0, 1, 0, 1.0]}), "agent[3] is 1.0, expected a non-negative integer"),
    (entry_text(**{"columns.episode": [0, 0, 0, True]}), "episode[3] is True, expected a non-negative integer"),
    (entry_text(**{"columns.action": [1, 3, -1, 0]}), "action[2] is -1, expected a non-negative integer"),
    (entry_text(**{"columns.reward": [0.0, "0", 0.5, 0.5]}), "reward[1] is '0', expected a finite number"),
    (entry_text(**{"columns.reward": [0.0, 0.0, float("nan"), 0.5]}), "reward[2] is nan, expected a finite number"),
])
def test_a_broken_archive_is_refused_naming_the_file_the_entry_and_the_defect(tmp_path, text, message):
    path = tmp_path / "traces.json"
    path.write_text(text)
    with pytest.raises(TraceArchiveError) as err:
        read_trace_archive(path)
    assert str(path) in str(err.value) and message in str(err.value)
    assert isinstance(err.value, ValueError)


def test_an_entry_twice_is_refused(tmp_path):
    path = tmp_path / "traces.json"
    one = json.loads(entry_text())["traces"][0]
    path.write_text(json.dumps({"format": "diomix option trace archive", "version": 1, "traces": [one, one]}))
    with pytest.raises(TraceArchiveError, match=r"traces\[1\] \(.*, t_env 100\) repeats traces\[0\]"):
        read_trace_archive(path)


def test_a_whole_reward_is_read_as_a_float(tmp_path):
    path = tmp_path / "traces.json"
    path.write_text(entry_text(**{"columns.reward": [0, 0, 1, 1]}))
    assert read_trace_archive(path)[0].columns["reward"] == [0.0, 0.0, 1.0, 1.0]


CSV = "episode,t,agent,option,action,reward\n0,0,0,0,1,0\n0,0,1,2,3,0\n0,1,0,0,1,0.5\n0,1,1,1,0,0.5\n"


def test_a_trace_csv_is_read_as_typed_columns(tmp_path):
    path = tmp_path / "100.csv"
    path.write_text(CSV)
    assert read_trace_csv(path) == an_entry().columns


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty file"),
    ("episode,t,agent,option,reward\n0,0,0,0,0\n", "line 1: header 'episode,t,agent,option,reward'"),
    ("episode,t,agent,option,action,reward\n", "no rows after the header"),
    (CSV + "0,2,0,0\n", "line 6: 4 cells, expected 6"),
    (CSV.replace("0,1,1,1,0,0.5", "0,1,x,1,0,0.5"), "line 5: agent is 'x', expected a non-negative integer"),
    (CSV.replace("0,0,1,2,3,0", "0,0,1,-2,3,0"), "line 3: option is '-2', expected a non-negative integer"),
    (CSV.replace("0,0,1,2,3,0", "0,0,1,2,3.0,0"), "line 3: action is '3.0', expected a non-negative integer"),
    (CSV.replace("0,1,0,0,1,0.5", "0,1,0,0,1,nan"), "line 4: reward is 'nan', expected a finite number"),
    (CSV.replace("0,1,0,0,1,0.5", "0,1,0,0,1,"), "line 4: reward is '', expected a finite number"),
])
def test_a_malformed_trace_csv_is_refused_naming_the_file_and_the_line(tmp_path, text, message):
    path = tmp_path / "100.csv"
    path.write_text(text)
    with pytest.raises(TraceFileError) as err:
        read_trace_csv(path)
    assert str(path) in str(err.value) and message in str(err.value)


@pytest.mark.parametrize(("text", "message"), [
    (None, "missing"), ("[\"N\",", "cannot read it as JSON"), ('{"0": "N"}', "expected a JSON list of strings"),
    ('["N", 2]', "expected a JSON list of strings"),
])
def test_malformed_action_names_are_refused_naming_the_file(tmp_path, text, message):
    path = tmp_path / "action_names.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(TraceFileError) as err:
        read_action_names(path)
    assert str(path) in str(err.value) and message in str(err.value)
    path.write_text('["N", "E"]')
    assert read_action_names(path) == ["N", "E"]
