"""A trace archive: test phases' option traces as plain JSON, small enough to keep in the repository.

A test phase of a run with ``option_trace_episodes=n`` writes its first n greedy episodes to
``<local_results_path>/option_traces/<token>/<t_env>.csv`` (columns ``TRACE_COLUMNS``, one row per
filled step and agent) and the env's action names to ``action_names.json`` beside them
(controllers/option_analytics.py). A results folder that is not kept between sessions takes figures 4
and 5 with it; the archive keeps what they are drawn from (``tools/archive_traces.py`` fills it,
``tools/plot_options.py --archive`` draws from it). JSON only: an archive is data, never code
(nothing here unpickles).

Layout: ``{"format": FORMAT, "version": VERSION, "traces": [{"run": token, "t_env": int,
"action_names": [str, ...], "columns": {"episode": [...], "t": [...], "agent": [...], "option":
[...], "action": [...], "reward": [...]}}, ...]}``, entries sorted by (run, t_env), one line each;
the columns are the CSV's, column by column (row r of the trace is every column's value r).

This module also reads the files a test phase writes, strictly (``read_trace_csv``,
``read_action_names``): a figure drawn from a truncated or hand-edited trace would look like a
finding.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from utils.json_archive import read_entries, write_entries

FORMAT = "diomix option trace archive"
VERSION = 1
INT_COLUMNS = ("episode", "t", "agent", "option", "action")
# controllers/option_analytics.TRACE_COLUMNS, not imported from there: that module pulls in torch, which
# the plot and archive tools do not otherwise need (tests/utils/test_trace_archive.py checks they agree).
TRACE_COLUMNS = (*INT_COLUMNS, "reward")

Row = dict[str, int | float]


class TraceArchiveError(ValueError):
    """An archive file that cannot be read as a trace archive (names the file, the entry and what is wrong)."""


class TraceFileError(ValueError):
    """A trace CSV or ``action_names.json`` that cannot be read as one (names the file, and the line)."""


@dataclass
class TraceEntry:
    """One test phase's trace: ``columns`` maps each of ``TRACE_COLUMNS`` to a list, all of one
    length (the trace's rows: one per filled step and agent); ints for ``INT_COLUMNS``, floats for
    ``reward``. ``action_names[u]`` names action ``u``."""

    run: str
    t_env: int
    action_names: list[str]
    columns: dict[str, list]

    def rows(self) -> list[Row]:
        """The trace as row dicts ``{column: value}``, in the CSV's order."""
        return trace_rows(self.columns)


def trace_rows(columns: dict[str, list]) -> list[Row]:
    """Row dicts ``{column: value}`` of ``TRACE_COLUMNS`` from columns of equal length."""
    return [dict(zip(TRACE_COLUMNS, values)) for values in zip(*(columns[c] for c in TRACE_COLUMNS))]


def uncovered_action(names: list[str], actions: list[int]) -> int | None:
    """The largest action in ``actions`` that ``names`` has no name for, None when all are named."""
    top = max(actions, default=-1)
    return top if top >= len(names) else None


def read_trace_csv(path: Path) -> dict[str, list]:
    """The columns (``TRACE_COLUMNS`` -> list, ints and float rewards) of the trace CSV at ``path``.

    Strict: the header must be ``TRACE_COLUMNS``, every row must have one cell per column,
    non-negative integers in ``INT_COLUMNS`` and a finite reward, and there must be a row;
    anything else raises TraceFileError naming the file and the line."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            return _parse_csv(path, csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise TraceFileError(f"trace {path}: cannot read it ({err})") from None


def _parse_csv(path: Path, reader: Any) -> dict[str, list]:
    """``read_trace_csv``'s checks over a csv.reader (``line_num`` names the physical line)."""
    header = next(reader, None)
    if header is None:
        raise TraceFileError(f"trace {path}: empty file (expected the header {','.join(TRACE_COLUMNS)})")
    if tuple(header) != TRACE_COLUMNS:
        raise TraceFileError(f"trace {path}, line 1: header {','.join(header)!r}, expected {','.join(TRACE_COLUMNS)!r}")
    columns: dict[str, list] = {c: [] for c in TRACE_COLUMNS}
    for cells in reader:
        where = f"trace {path}, line {reader.line_num}"
        if len(cells) != len(TRACE_COLUMNS):
            raise TraceFileError(f"{where}: {len(cells)} cells, expected {len(TRACE_COLUMNS)}")
        for column, cell in zip(TRACE_COLUMNS, cells):
            columns[column].append(_parse_cell(where, column, cell))
    if not columns["episode"]:
        raise TraceFileError(f"trace {path}: no rows after the header")
    return columns


def _parse_cell(where: str, column: str, cell: str) -> int | float:
    """One CSV cell as its column's type (plain digits for the int columns: no sign, space or ``_``)."""
    if column in INT_COLUMNS:
        if not (cell.isascii() and cell.isdigit()):
            raise TraceFileError(f"{where}: {column} is {cell!r}, expected a non-negative integer")
        return int(cell)
    try:
        value = float(cell)
        if math.isfinite(value):
            return value
    except ValueError:
        pass
    raise TraceFileError(f"{where}: {column} is {cell!r}, expected a finite number")


def read_action_names(path: Path) -> list[str]:
    """The action names in ``path`` (an ``action_names.json``: a JSON list of strings)."""
    path = Path(path)
    if not path.is_file():
        raise TraceFileError(f"action names {path}: missing (a run writes it beside its traces)")
    try:
        names = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise TraceFileError(f"action names {path}: cannot read it as JSON ({err})") from None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise TraceFileError(f"action names {path}: expected a JSON list of strings")
    return names


def read_trace_archive(path: Path) -> list[TraceEntry]:
    """The entries of the trace archive at ``path``, in file order ([] when the file does not exist yet)."""
    traces = read_entries(path, "trace archive", FORMAT, VERSION, "traces", TraceArchiveError)
    return _parse_traces(Path(path), traces)


def _parse_traces(path: Path, traces: list) -> list[TraceEntry]:
    """Every entry checked (``_parse_entry``), and no (run, t_env) twice."""
    entries: list[TraceEntry] = []
    seen: dict[tuple[str, int], int] = {}
    for index, item in enumerate(traces):
        entry = _parse_entry(path, index, item)
        key = (entry.run, entry.t_env)
        if key in seen:
            raise TraceArchiveError(f"trace archive {path}: traces[{index}] ({entry.run}, t_env {entry.t_env}) "
                                    f"repeats traces[{seen[key]}]")
        seen[key] = index
        entries.append(entry)
    return entries


def _parse_entry(path: Path, index: int, item: Any) -> TraceEntry:
    """One ``traces`` entry, checked field by field (TraceArchiveError naming the entry and the defect)."""
    where = f"trace archive {path}: traces[{index}]"
    if not isinstance(item, dict):
        raise TraceArchiveError(f"{where} is not an object")
    run, t_env, names, columns = (item.get(k) for k in ("run", "t_env", "action_names", "columns"))
    if not isinstance(run, str) or not run:
        raise TraceArchiveError(f"{where}: \"run\" must be a non-empty string")
    if not _is_count(t_env):
        raise TraceArchiveError(f"{where} ({run}): \"t_env\" must be a non-negative integer, got {t_env!r}")
    where = f"{where} ({run}, t_env {t_env})"
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise TraceArchiveError(f"{where}: \"action_names\" must be a list of strings")
    columns = _parse_columns(where, columns)
    missing = uncovered_action(names, columns["action"])
    if missing is not None:
        raise TraceArchiveError(f"{where}: {len(names)} action names, but the trace takes action {missing}")
    return TraceEntry(run, t_env, list(names), columns)


def _parse_columns(where: str, columns: Any) -> dict[str, list]:
    """``columns`` checked: exactly ``TRACE_COLUMNS``, lists of one non-zero length, the values'
    types; returned with float rewards (JSON may hold a whole reward as an int)."""
    if not isinstance(columns, dict):
        raise TraceArchiveError(f"{where}: \"columns\" must be an object")
    for column in TRACE_COLUMNS:
        if not isinstance(columns.get(column), list):
            raise TraceArchiveError(f"{where}: column {column!r} is missing or not a list")
    extra = sorted(set(columns) - set(TRACE_COLUMNS))
    if extra:
        raise TraceArchiveError(f"{where}: unexpected columns {extra}")
    lengths = {column: len(columns[column]) for column in TRACE_COLUMNS}
    if len(set(lengths.values())) != 1:
        raise TraceArchiveError(f"{where}: columns of different lengths {lengths}")
    if not lengths["episode"]:
        raise TraceArchiveError(f"{where}: the columns hold no rows")
    for column in INT_COLUMNS:
        bad = next((i for i, v in enumerate(columns[column]) if not _is_count(v)), None)
        if bad is not None:
            raise TraceArchiveError(
                f"{where}: {column}[{bad}] is {columns[column][bad]!r}, expected a non-negative integer")
    bad = next((i for i, v in enumerate(columns["reward"]) if not _is_finite_number(v)), None)
    if bad is not None:
        raise TraceArchiveError(f"{where}: reward[{bad}] is {columns['reward'][bad]!r}, expected a finite number")
    return {**{c: list(columns[c]) for c in INT_COLUMNS}, "reward": [float(v) for v in columns["reward"]]}


def _is_count(value: Any) -> bool:
    """A non-negative JSON integer (``True`` is an int to Python, not to the archive)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def write_trace_archive(path: Path, traces: list[TraceEntry]) -> Path:
    """Write ``traces`` to ``path`` sorted by (run, t_env), atomically (a temporary file renamed
    over it, so a kill mid-write leaves the previous archive); returns ``path``. The entries are
    checked as ``read_trace_archive`` checks them, before anything is written: no archive this
    writes is one it would refuse to read."""
    path = Path(path)
    entries = [{"run": e.run, "t_env": e.t_env, "action_names": list(e.action_names),
                "columns": {c: list(e.columns.get(c, [])) for c in TRACE_COLUMNS}}
               for e in sorted(traces, key=lambda e: (e.run, e.t_env))]
    _parse_traces(path, entries)
    # compact separators within a line: the columns are long lists of small numbers
    return write_entries(path, FORMAT, VERSION, "traces", entries, separators=(",", ":"))
