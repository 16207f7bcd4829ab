"""Collect every sacred run under ``results/sacred/`` into one tidy CSV and a summary table.

    python src/tools/collect.py [--results results] [--out results/collected] [--keys beta_lambda,...]
        [--metrics test_option_duration_mean,...] [--last 3] [--archive docs/results/GRID.json]
        [--envs smax_2s3z,smax_3s_vs_5z] [--where t_max=2000000]

``runs.csv`` has one row per logged value: alg, env, map, seed, t_env, metric, value, run (the
sacred dir relative to results/sacred), then one column per *variant key*: a config key whose
value differs between runs of the same (alg, env, map), seed aside (e.g. ``beta_lambda`` in the
figure 6c ablation), plus the ``--keys`` asked for. ``summary.csv`` (also printed) has, per (alg,
env, map, variant), the median and 25/75 percentiles over seeds of the final test return and win
rate (and of any ``--metrics``), a run's final value being the mean of its last ``--last`` test
phases (default 1); ``summary.md`` holds it as a Markdown table, the tables of docs/reproduce.md
(``tools/summary_table.py``). Only COMPLETED training runs count (no ``evaluate=True`` records);
where one seed of a variant completed more than once, the newest record is kept, as it is of
records of one run token (a run continued to a larger ``t_max``). A resumed run's metrics are led by
those of the runs it continues, up to its checkpoint (``runs.records.with_predecessors``). The records that do not count are
listed by status on stderr, a RUNNING record whose heartbeat stopped more than ``--dead-after``
minutes ago (killed: SIGKILL, the OOM killer, a lost node) as DEAD, apart from the live ones. A
COMPLETED record is never counted in part: one whose config names no run, or whose metrics (or
those of a run it continues) are unreadable, of unequal lengths, or not numbers, or whose
predecessor is gone, is listed as ``not counted: corrupt <run>: <file>: <what>``.

With ``--archive FILE`` (``runs/archive.py``) the runs FILE holds count as collected too, and
FILE is rewritten to hold every run counted (their ``test_*`` and ``diag_*`` metrics): a grid that spans
machines which do not keep their results folder grows its archive session by session, and the
figures and tables come from the archive alone (``--results`` may then hold no runs). An archive
with an entry that names no run or a metric that is not whole is refused (exit status 2, naming the
file, the entry and the metric) and left as it is: dropping the entry would delete a committed run.
``--envs`` (env labels, the folder names of ``results/sacred/``: ``smax_2s3z``, ``mpe_spread``)
collects only the runs of those envs from ``--results``, so that one results folder can feed one
archive per figure; an archive's own runs always count. ``--where KEY=VALUE`` (repeatable,
dotted for env_args, the value read as YAML) likewise keeps only the runs under ``--results``
whose config has that value, e.g. one budget of a grid whose runs were continued to a larger one.
"""
from __future__ import annotations

import argparse
import csv
import json
import runpy
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import ArchiveError, ArchivedRun, read_archive, write_archive  # noqa: E402
from runs.layout import ResultsFolder  # noqa: E402
from runs.names import env_label  # noqa: E402
from runs.records import (STALE_AFTER_S, RecordError, read_config, read_json, read_metrics,  # noqa: E402
                          record_status, record_token, utc_now, with_predecessors)
from sweeps.plan import SweepError, parse_override_items  # noqa: E402
from tools.summary_table import markdown_table  # noqa: E402

TIDY_COLUMNS = ["alg", "env", "map", "seed", "t_env", "metric", "value", "run"]
# Keys that never make a variant: identity columns, and keys that say where/how a run executed.
NOT_VARIANTS = {"name", "env", "env_args.map_name", "seed", "local_results_path", "torch_threads", "use_cuda",
                "use_tensorboard", "save_model", "save_model_interval", "keep_checkpoints", "checkpoint_path",
                "load_step", "resume", "evaluate"}
FINAL_METRICS = {"test_return": "test_return_mean", "test_won": "test_won_mean"}


@dataclass
class Record:
    """One completed run: a sacred record (``run`` its dir relative to results/sacred) or an
    archived one (``run`` its token)."""

    run: str
    config: dict[str, Any]
    metrics: dict[str, dict[str, list]]
    start_time: str
    token: str = ""

    def archived(self) -> ArchivedRun:
        """This run as an archive entry, named by its token (unique across machines)."""
        return ArchivedRun(self.token or self.run, self.config, self.metrics, self.start_time)

    @property
    def flat_config(self) -> dict[str, Any]:
        """The config with env_args flattened to dotted ``env_args.KEY`` keys."""
        flat = {k: v for k, v in self.config.items() if k != "env_args"}
        flat.update({f"env_args.{k}": v for k, v in self.config.get("env_args", {}).items()})
        return flat

    @property
    def identity(self) -> tuple[str, str, str]:
        """(alg name, env, map name or "")."""
        return self.config["name"], self.config["env"], str(self.config.get("env_args", {}).get("map_name", ""))


def read_records(results: Path, stale_after_s: float = STALE_AFTER_S) -> tuple[list[Record], dict[str, list[str]],
                                                                             dict[str, str]]:
    """Every COMPLETED, non-evaluation sacred run under ``results/sacred/*/*/<id>/``; the run dirs
    of the other records by status (``runs.records.record_status``: DEAD for a RUNNING record
    without a heartbeat for ``stale_after_s``; UNREADABLE for a run.json that cannot be read); and
    ``{run dir: why}`` of the COMPLETED records that cannot be counted whole (``completed_record``)."""
    records = []
    others: dict[str, list[str]] = {}
    corrupt: dict[str, str] = {}
    now = utc_now()
    folder = ResultsFolder(results)
    for run_json in folder.sacred_run_files():
        run_dir = run_json.parent
        rel = run_dir.relative_to(folder.sacred).as_posix()
        try:
            run = json.loads(run_json.read_text())
            status = record_status(run, now, stale_after_s)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
            others.setdefault("UNREADABLE", []).append(rel)  # a record being written, or a broken one
            continue
        if status != "COMPLETED":
            if not read_json(run_dir / "config.json").get("evaluate"):
                others.setdefault(status, []).append(rel)
            continue
        try:
            config = read_config(run_dir / "config.json")
            if not config.get("evaluate"):
                records.append(completed_record(run_dir, rel, run, config))
        except RecordError as err:
            corrupt[rel] = str(err)
    return records, others, corrupt


def completed_record(run_dir: Path, rel: str, run: dict[str, Any], config: dict[str, Any]) -> Record:
    """The COMPLETED record in ``run_dir`` (``rel`` under results/sacred; ``run`` and ``config`` its
    run.json and config.json), its metrics led by those of the runs it continues; raises RecordError
    naming the file when a metrics.json of it or of its predecessors is corrupt (unreadable, lengths
    that differ, steps that are not integers, values that are not numbers) or a predecessor is
    missing: counted, it would be a shorter or an invented curve."""
    metrics = with_predecessors(run_dir, read_metrics(run_dir / "metrics.json"))
    return Record(rel, config, metrics, run.get("start_time", ""), record_token(run_dir))


def archived_records(path: Path) -> list[Record]:
    """The runs of the archive at ``path`` as records (their ``run`` and ``token`` the archived id)."""
    return [Record(r.run, r.config, r.metrics, r.start_time, r.run) for r in read_archive(path)]


def describe_others(others: dict[str, list[str]], stale_after_s: float) -> str:
    """One line per status of the records that do not count, DEAD ones named run by run."""
    notes = {"RUNNING": "live", "DEAD": f"RUNNING, but no heartbeat for over {stale_after_s / 60:g} min: killed"}
    lines = []
    for status, runs in sorted(others.items()):
        named = f": {', '.join(runs)}" if status == "DEAD" else ""
        note = f" ({notes[status]})" if status in notes else ""
        lines.append(f"not counted: {len(runs)} {status}{note}{named}")
    return "\n".join(lines)


def describe_corrupt(corrupt: dict[str, str]) -> str:
    """One line per COMPLETED record that is not counted because it is corrupt, with why."""
    return "\n".join(f"not counted: corrupt {rel}: {why}" for rel, why in sorted(corrupt.items()))


def selected(record: Record, envs: set[str], where: dict[str, Any]) -> bool:
    """True when ``record`` is of one of ``envs`` (any when empty) and its config has every
    ``where`` value (dotted keys for env_args)."""
    flat = record.flat_config
    return (not envs or env_label(record.config) in envs) and all(k in flat and flat[k] == v for k, v in where.items())


def newest_per_token(records: list[Record]) -> list[Record]:
    """One record per run token, the newest: a run continued past its ``t_max`` (a resume with a
    larger one) keeps its token, and its newer record holds the older one's metrics too
    (``with_predecessors``). Records without a token (runs started by hand) are all kept."""
    newest: dict[str, Record] = {}
    for record in sorted(records, key=lambda r: r.start_time):
        newest[record.token or f"run:{record.run}"] = record
    return list(newest.values())


def variant_keys(records: list[Record], extra: list[str] = ()) -> list[str]:
    """Config keys whose value differs within some (alg, env, map) group, plus ``extra``. A run
    recorded before a key existed (its config lacks it) differs from none: as a sweep matches
    records (``sweeps.plan.configs_agree``), only the keys both configs have count."""
    groups: dict[tuple, list[dict]] = {}
    for record in records:
        groups.setdefault(record.identity, []).append(record.flat_config)
    keys = set(extra)
    for configs in groups.values():
        for key in set().union(*configs) - NOT_VARIANTS:
            if len({json.dumps(c[key], sort_keys=True) for c in configs if key in c}) > 1:
                keys.add(key)
    return sorted(keys)


def counted(records: list[Record], extra_keys: list[str]) -> tuple[list[Record], list[str]]:
    """The records a collection counts, one per run token and then per (alg, env, map, variant,
    seed), and its variant keys (``variant_keys`` with ``extra_keys``)."""
    records = newest_per_token(records)
    keys = variant_keys(records, extra_keys)
    return latest_per_seed(records, keys), keys


def _cell(value: Any) -> str:
    """A variant value as CSV text: strings as they are, "" for a key the run lacks, else JSON."""
    if value is None:
        return ""
    return value if isinstance(value, str) else json.dumps(value)


def latest_per_seed(records: list[Record], keys: list[str]) -> list[Record]:
    """Keep the newest record of each (alg, env, map, variant, seed): a re-run replaces."""
    newest: dict[tuple, Record] = {}
    for record in sorted(records, key=lambda r: r.start_time):
        flat = record.flat_config
        newest[(*record.identity, *(_cell(flat.get(k)) for k in keys), record.config["seed"])] = record
    return sorted(newest.values(), key=lambda r: r.run)


def tidy_rows(records: list[Record], keys: list[str]) -> list[dict[str, Any]]:
    """One row per (run, metric, logged step)."""
    rows = []
    for record in records:
        alg, env, map_name = record.identity
        variant = {k: _cell(record.flat_config.get(k)) for k in keys}
        for metric in sorted(record.metrics):
            series = record.metrics[metric]
            for step, value in zip(series.get("steps", []), series.get("values", [])):
                rows.append({"alg": alg, "env": env, "map": map_name, "seed": record.config["seed"], "t_env": step,
                             "metric": metric, "value": value, "run": record.run, **variant})
    return rows


def summarise(records: list[Record], keys: list[str], metrics: dict[str, str] | None = None,
              last: int = 1) -> list[dict[str, Any]]:
    """Per (alg, env, map, variant): seeds, median t_env of the last test, and median / 25th /
    75th percentile over seeds of each run's final value of every ``metrics`` entry (short name
    -> metric; default: test return and win rate), a run's final value being the mean of its
    ``last`` logged values ("" where not logged)."""
    metrics = metrics or FINAL_METRICS
    groups: dict[tuple, list[Record]] = {}
    for record in records:
        flat = record.flat_config
        groups.setdefault((*record.identity, *(_cell(flat.get(k)) for k in keys)), []).append(record)
    rows = []
    for group, members in sorted(groups.items()):
        row: dict[str, Any] = dict(zip(["alg", "env", "map", *keys], group))
        row["seeds"] = len(members)
        last_steps = [m.metrics[FINAL_METRICS["test_return"]]["steps"][-1] for m in members
                      if m.metrics.get(FINAL_METRICS["test_return"], {}).get("steps")]
        row["t_env"] = int(np.median(last_steps)) if last_steps else ""
        for short, metric in metrics.items():
            finals = [np.mean(m.metrics[metric]["values"][-last:]) for m in members
                      if m.metrics.get(metric, {}).get("values")]
            p25, median, p75 = np.percentile(finals, [25, 50, 75]) if finals else ("", "", "")
            row.update({f"{short}_median": median, f"{short}_p25": p25, f"{short}_p75": p75})
        rows.append(row)
    return rows


def parse_metrics(text: str) -> dict[str, str]:
    """``--metrics`` ``short=metric,...`` (or bare metric names) after the default two."""
    extra = {}
    for item in filter(None, text.split(",")):
        short, _, metric = item.partition("=")
        extra[short if metric else short.removeprefix("test_").removesuffix("_mean")] = metric or short
    return {**FINAL_METRICS, **extra}


def write_csv(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> Path:
    """Write ``rows`` with a header of ``columns``; returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return path


def format_table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """A plain aligned text table (floats to 3 decimals)."""
    def text(value: Any) -> str:
        return f"{value:.3f}" if isinstance(value, (float, np.floating)) else str(value)

    cells = [columns] + [[text(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in cells)


def main(argv: list[str] | None = None) -> int:
    """Collect RESULTS into OUT/runs.csv and OUT/summary.csv and print the summary; exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("results"), help="the local_results_path of the runs")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: RESULTS/collected)")
    parser.add_argument("--keys", default="", help="comma-separated config keys to add as columns (dotted for env_args)")
    parser.add_argument("--metrics", default="", help="more summary metrics, comma-separated, as metric or short=metric "
                        "(e.g. test_option_duration_mean)")
    parser.add_argument("--last", type=int, default=1, help="a run's final value: the mean of its last N logged values")
    parser.add_argument("--dead-after", type=float, default=STALE_AFTER_S / 60,
                        help="minutes without a heartbeat after which a RUNNING record counts as DEAD")
    parser.add_argument("--archive", type=Path, default=None,
                        help="a run archive (JSON) whose runs count too, rewritten to hold every run counted")
    parser.add_argument("--envs", default="",
                        help="comma-separated env labels (e.g. smax_2s3z,mpe_spread): collect only their runs from RESULTS")
    parser.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                        help="collect only the runs from RESULTS whose config has this value (repeatable)")
    args = parser.parse_args(argv)
    if args.last < 1:
        print(f"--last must be >= 1, got {args.last}", file=sys.stderr)
        return 2
    metrics = parse_metrics(args.metrics)
    try:
        where = parse_override_items(args.where)
    except SweepError as err:
        print(f"--where: {err}", file=sys.stderr)
        return 2
    out = args.out or args.results / "collected"
    try:
        archived = archived_records(args.archive) if args.archive else []
    except ArchiveError as err:
        print(err, file=sys.stderr)
        return 2
    records, others, corrupt = read_records(args.results, args.dead_after * 60)
    envs = {e for e in args.envs.split(",") if e}
    records = [r for r in records if selected(r, envs, where)]
    if others:
        print(describe_others(others, args.dead_after * 60), file=sys.stderr)
    if corrupt:
        print(describe_corrupt(corrupt), file=sys.stderr)
    if not records and not archived:
        print(f"no completed runs under {ResultsFolder(args.results).sacred}" + (f" of envs {args.envs}" if envs else "")
              + (f" with {', '.join(args.where)}" if where else "")
              + (f" or in {args.archive}" if args.archive else ""), file=sys.stderr)
        return 1
    records, keys = counted(archived + records, [k for k in args.keys.split(",") if k])
    if args.archive:
        write_archive(args.archive, [r.archived() for r in records])
        print(f"archive {args.archive} now holds {len(records)} runs (held {len(archived)})")
    runs = write_csv(out / "runs.csv", tidy_rows(records, keys), TIDY_COLUMNS + keys)
    summary_columns = ["alg", "env", "map", *keys, "seeds", "t_env"] + [
        f"{short}_{stat}" for short in metrics for stat in ("median", "p25", "p75")]
    summary_rows = summarise(records, keys, metrics, args.last)
    summary = write_csv(out / "summary.csv", summary_rows, summary_columns)
    table = out / "summary.md"
    table.write_text(markdown_table(summary_rows, keys, list(metrics)))
    print(format_table(summary_rows, summary_columns))
    print(f"\n{len(records)} runs -> {runs}, {summary} and {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
