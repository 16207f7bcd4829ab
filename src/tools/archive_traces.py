"""Merge the option traces of a results folder into a trace archive (utils/trace_archive.py).

    python src/tools/archive_traces.py --results results --archive docs/results/GRID_traces.json
        [--runs TOKEN1,TOKEN2] [--steps last|all]

Reads ``RESULTS/option_traces/<token>/<t_env>.csv`` of every token (or of the ``--runs`` named),
with the ``action_names.json`` beside them; ``--steps last`` (the default) takes only each token's
largest t_env, ``--steps all`` every one. The entries join those ARCHIVE already holds, one of the
same (run, t_env) replacing the archived one, and ARCHIVE is rewritten; a line per entry says
whether it was added, replaced or unchanged. Any unreadable trace, names file or archive is an
error naming the file (exit status 1) and ARCHIVE is left as it was: a figure must not be drawn
from half a grid's traces.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.layout import ResultsFolder  # noqa: E402
from utils.trace_archive import (TraceArchiveError, TraceEntry, TraceFileError, read_action_names,  # noqa: E402
                                 read_trace_archive, read_trace_csv, uncovered_action, write_trace_archive)


class SelectionError(ValueError):
    """``--results`` / ``--runs`` name no traces to archive."""


def trace_files(token_dir: Path) -> dict[int, Path]:
    """The traces of one run: t_env -> ``<t_env>.csv`` (other files, e.g. figures drawn beside them, aside)."""
    return {int(p.stem): p for p in token_dir.glob("*.csv") if p.stem.isascii() and p.stem.isdigit()}


def select_traces(results: Path, runs: list[str], steps: str) -> dict[str, dict[int, Path]]:
    """token -> {t_env: CSV} of the traces to archive: every token under ``results/option_traces``
    (or those of ``runs``), each with only its largest t_env when ``steps`` is ``last``."""
    root = ResultsFolder(results).option_traces
    available = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    unknown = [token for token in runs if token not in available]
    if unknown:
        raise SelectionError(f"no traces of {', '.join(unknown)} under {root} (it holds: {', '.join(available) or 'none'})")
    selected = {token: trace_files(root / token) for token in runs or available}
    # A run that never reached a test phase has a folder and no trace; it is an error only when named.
    for token in [t for t, files in selected.items() if not files]:
        if runs:
            raise SelectionError(f"{root / token}: no <t_env>.csv traces")
        print(f"{root / token}: no <t_env>.csv traces, skipped", file=sys.stderr)
        del selected[token]
    if not selected:
        raise SelectionError(f"no traces under {root}")
    if steps == "last":
        selected = {token: {max(files): files[max(files)]} for token, files in selected.items()}
    return selected


def read_run_traces(token: str, files: dict[int, Path]) -> list[TraceEntry]:
    """One run's traces as archive entries, with the action names of its ``action_names.json``."""
    names_file = next(iter(files.values())).parent / "action_names.json"
    names = read_action_names(names_file)
    entries = []
    for t_env, path in sorted(files.items()):
        columns = read_trace_csv(path)
        missing = uncovered_action(names, columns["action"])
        if missing is not None:
            raise TraceFileError(f"action names {names_file}: {len(names)} names, but {path} takes action {missing}")
        entries.append(TraceEntry(token, t_env, names, columns))
    return entries


def merge(held: list[TraceEntry], new: list[TraceEntry]) -> tuple[list[TraceEntry], list[str]]:
    """``held`` with ``new`` added, an entry of ``new`` replacing the held one of its (run, t_env);
    returns the merged entries and a line per entry of ``new`` (added / replaced / unchanged)."""
    merged = {(e.run, e.t_env): e for e in held}
    lines = []
    for entry in new:
        key = (entry.run, entry.t_env)
        old = merged.get(key)
        verb = "added" if old is None else "unchanged" if old == entry else "replaced"
        episodes = len(set(entry.columns["episode"]))
        lines.append(f"{verb} {entry.run} t_env {entry.t_env} ({episodes} episodes, {len(entry.columns['episode'])} rows)")
        merged[key] = entry
    return list(merged.values()), lines


def main(argv: list[str] | None = None) -> int:
    """Archive the selected traces of ``--results`` into ``--archive``; exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True, help="the local_results_path of the runs")
    parser.add_argument("--archive", type=Path, required=True, help="the trace archive (JSON) to merge into")
    parser.add_argument("--runs", default="", help="comma-separated run tokens (default: every run with traces)")
    parser.add_argument("--steps", choices=("last", "all"), default="last",
                        help="each run's last trace (largest t_env) or all of them")
    args = parser.parse_args(argv)
    runs = [token for token in args.runs.split(",") if token]
    try:
        held = read_trace_archive(args.archive)
        selected = select_traces(args.results, runs, args.steps)
        new = [entry for token, files in selected.items() for entry in read_run_traces(token, files)]
        merged, lines = merge(held, new)
        write_trace_archive(args.archive, merged)
    except (TraceArchiveError, TraceFileError, SelectionError) as err:
        print(f"archive_traces: {err}", file=sys.stderr)
        return 1
    print("\n".join(lines))
    print(f"archive {args.archive} now holds {len(merged)} traces (held {len(held)})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
