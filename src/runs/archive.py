"""A run archive: the completed runs of a grid as plain JSON, small enough to keep in the repository.

A machine that does not keep its results folder between sessions (a CI runner, a preemptible
cloud node, a workstation whose home is re-laid) loses every finished run of a grid that spans
sessions. The archive keeps what the figures and tables are made of, per completed run: its
config (so a sweep can tell that a spec is done exactly as it tells it from a sacred record),
its ``test_*`` metrics (and the learner's ``diag_*`` diagnostics, where it logged them), its start time
and the timestamps of its test phases (``DATED_METRIC``). ``collect.py --archive FILE`` merges the runs it
collects into FILE and counts FILE's runs as collected; ``sweep.py --archive FILE`` skips the
specs FILE holds. JSON only: an archive is data, never code (nothing here unpickles).

Layout: ``{"format": FORMAT, "version": VERSION, "runs": [{"run": id, "start_time": ..., "config":
{...}, "metrics": {name: {"steps": [...], "values": [...][, "timestamps": [...]]}}}, ...]}``, runs sorted by id; a run's id
is its token (``<alg>_<env>_seed<S>_<12 hex>`` for a sweep's run), unique across machines.
"""
from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from runs.records import config_defect, series_defect
from utils.json_archive import read_entries, write_entries

FORMAT = "diomix run archive"
VERSION = 1
# what a figure or table reads: the test phases, and the learner diagnostics (``log_diagnostics``)
ARCHIVED_METRIC_PREFIXES = ("test_", "diag_")
# the one series whose sacred timestamps are kept: they date every test phase, so a wall-clock
# figure (the quick start's time to a 90 % win rate) can be read against the run's start_time
DATED_METRIC = "test_return_mean"


class ArchiveError(ValueError):
    """An archive file that cannot be read as one (names the file and what is wrong)."""


@dataclass
class ArchivedRun:
    """One completed run: ``metrics`` maps a metric name to ``{"steps": [...], "values": [...]}``."""

    run: str
    config: dict[str, Any]
    metrics: dict[str, dict[str, list]]
    start_time: str


def read_archive(path: Path) -> list[ArchivedRun]:
    """The runs of the archive at ``path`` ([] when the file does not exist yet)."""
    runs = read_entries(path, "run archive", FORMAT, VERSION, "runs", ArchiveError)
    return [_parse_run(Path(path), i, entry) for i, entry in enumerate(runs)]


def _parse_run(path: Path, index: int, entry: Any) -> ArchivedRun:
    """One ``runs`` entry, checked field by field: a config that names its run (name, env, env_args
    and seed: ``runs.records.config_defect``) and whole metrics (integer steps, numeric values,
    as many of each: ``series_defect``), so that an archived run is never any spec's and never a
    shorter curve."""
    where = f"run archive {path}: runs[{index}]"
    if not isinstance(entry, dict):
        raise ArchiveError(f"{where} is not an object")
    run, config, metrics, start = (entry.get(k) for k in ("run", "config", "metrics", "start_time"))
    if not isinstance(run, str) or not run:
        raise ArchiveError(f"{where}: \"run\" must be a non-empty string")
    defect = config_defect(config)
    if defect:
        raise ArchiveError(f"{where} ({run}): \"config\" must be a run's config: {defect}")
    if not isinstance(start, str):
        raise ArchiveError(f"{where} ({run}): \"start_time\" must be a string")
    if not isinstance(metrics, dict):
        raise ArchiveError(f"{where} ({run}): \"metrics\" must be an object")
    for name, series in metrics.items():
        defect = series_defect(series) or timestamps_defect(series)
        if defect:
            raise ArchiveError(f"{where} ({run}): metric {name!r} {defect}")
    return ArchivedRun(run, config, metrics, start)


def timestamps_defect(series: dict[str, list]) -> str:
    """Why the optional ``timestamps`` of a whole series are not one ISO time string per step, "" when
    they are (or are absent)."""
    stamps = series.get("timestamps")
    if stamps is None:
        return ""
    if not isinstance(stamps, list) or len(stamps) != len(series["steps"]):
        return f'needs "timestamps" as a list of one string per step ({len(series["steps"])})'
    bad = next((i for i, stamp in enumerate(stamps) if not isinstance(stamp, str) or not _is_iso_time(stamp)), None)
    return f'needs ISO time strings: timestamps[{bad}] is {stamps[bad]!r}' if bad is not None else ""


def _is_iso_time(text: str) -> bool:
    try:
        datetime.fromisoformat(text)
    except ValueError:
        return False
    return True


def _archived_series(name: str, series: dict[str, list]) -> dict[str, list]:
    """One metric as the archive keeps it: steps and values, and the timestamps of DATED_METRIC
    where the record has a readable one for every step (a resumed run's joined curve has none)."""
    kept = {"steps": list(series.get("steps", [])), "values": list(series.get("values", []))}
    stamps = series.get("timestamps")
    if name == DATED_METRIC and stamps and not timestamps_defect({**kept, "timestamps": stamps}):
        kept["timestamps"] = list(stamps)
    return kept


def write_archive(path: Path, runs: list[ArchivedRun]) -> Path:
    """Write ``runs`` (only their ``test_*`` and ``diag_*`` metrics, ``_archived_series``) to ``path``
    atomically; returns ``path``."""
    entries = [{"run": r.run, "start_time": r.start_time, "config": r.config,
                "metrics": {name: _archived_series(name, s)
                            for name, s in sorted(r.metrics.items()) if name.startswith(ARCHIVED_METRIC_PREFIXES)}}
               for r in sorted(runs, key=lambda r: r.run)]
    return write_entries(path, FORMAT, VERSION, "runs", entries)
