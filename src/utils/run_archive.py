"""A run archive: the completed runs of a grid as plain JSON, small enough to keep in the repository.

A machine that does not keep its results folder between sessions (a CI runner, a preemptible
cloud node, a workstation whose home is re-laid) loses every finished run of a grid that spans
sessions. The archive keeps what the figures and tables are made of, per completed run: its
config (so a sweep can tell that a spec is done exactly as it tells it from a sacred record),
its ``test_*`` metrics (and the learner's ``diag_*`` diagnostics, where it logged them) and its start time. ``collect.py --archive FILE`` merges the runs it
collects into FILE and counts FILE's runs as collected; ``sweep.py --archive FILE`` skips the
specs FILE holds. JSON only: an archive is data, never code (nothing here unpickles).

Layout: ``{"format": FORMAT, "version": VERSION, "runs": [{"run": id, "start_time": ..., "config":
{...}, "metrics": {name: {"steps": [...], "values": [...]}}}, ...]}``, runs sorted by id; a run's id
is its token (``<alg>_<env>_seed<S>_<12 hex>`` for a sweep's run), unique across machines.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from utils.json_archive import read_entries, write_entries
from utils.run_records import config_defect, series_defect

FORMAT = "diomix run archive"
VERSION = 1
# what a figure or table reads: the test phases, and the learner diagnostics (``log_diagnostics``)
ARCHIVED_METRIC_PREFIXES = ("test_", "diag_")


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
    and seed: ``utils.run_records.config_defect``) and whole metrics (integer steps, numeric values,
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
        defect = series_defect(series)
        if defect:
            raise ArchiveError(f"{where} ({run}): metric {name!r} {defect}")
    return ArchivedRun(run, config, metrics, start)


def write_archive(path: Path, runs: list[ArchivedRun]) -> Path:
    """Write ``runs`` (only their ``test_*`` and ``diag_*`` metrics) to ``path`` atomically; returns ``path``."""
    entries = [{"run": r.run, "start_time": r.start_time, "config": r.config,
                "metrics": {name: {"steps": list(s.get("steps", [])), "values": list(s.get("values", []))}
                            for name, s in sorted(r.metrics.items()) if name.startswith(ARCHIVED_METRIC_PREFIXES)}}
               for r in sorted(runs, key=lambda r: r.run)]
    return write_entries(path, FORMAT, VERSION, "runs", entries)
