"""Print archived runs' metrics over training as Markdown tables, one per run (docs/diomix.md).

    python src/tools/diagnostics_table.py docs/results/option_diagnosis.json \
        --metrics diag_mixer_slope,diag_adam_share_loss_lambda_trunk,test_ep_length_mean \
        [--every 50000] [--keys seed,option_trunk_grad,beta_lambda] [--where seed=0]

Each table is headed by the run's id and its ``--keys`` config values (dotted for env_args), and
has a row per multiple of ``--every`` env steps: each metric's value logged nearest to that step
(learner stats and test phases are logged on different steps), to 3 significant digits.
``--where KEY=VALUE`` (repeatable, the value read as YAML) keeps the runs whose config has that value.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path
from typing import Any

import yaml

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import ArchiveError, ArchivedRun, read_archive  # noqa: E402


def config_value(config: dict[str, Any], key: str) -> Any:
    """A dotted key's value in a run's config (None where it is absent)."""
    node: Any = config
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def nearest(series: dict[str, list], step: int) -> float | None:
    """The value of ``series`` logged nearest to ``step`` (None for an empty series)."""
    steps = series["steps"]
    if not steps:
        return None
    i = min(range(len(steps)), key=lambda j: abs(steps[j] - step))
    return series["values"][i]


def run_table(run: ArchivedRun, metrics: list[str], every: int, keys: list[str]) -> str:
    """One run's Markdown table (heading line, header, rows)."""
    label = ", ".join(f"{k}={config_value(run.config, k)}" for k in keys)
    last = max((s["steps"][-1] for s in run.metrics.values() if s["steps"]), default=0)
    lines = [f"{run.run}" + (f" ({label})" if label else ""), "",
             "| t_env | " + " | ".join(metrics) + " |", "|---|" + "---|" * len(metrics)]
    for step in range(0, last + 1, every):
        cells = []
        for metric in metrics:
            value = nearest(run.metrics[metric], step) if metric in run.metrics else None
            cells.append("-" if value is None else f"{value:.3g}")
        lines.append(f"| {step} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("archive", type=Path)
    parser.add_argument("--metrics", required=True, help="comma-separated metric names")
    parser.add_argument("--every", type=int, default=50000, help="env steps between rows")
    parser.add_argument("--keys", default="seed", help="comma-separated config keys that label each run")
    parser.add_argument("--where", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    if args.every < 1:
        parser.error(f"--every must be at least 1, got {args.every}")
    wanted = {}
    for item in args.where:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--where {item!r} is not of the form KEY=VALUE")
        wanted[key] = yaml.safe_load(value)
    if not args.archive.is_file():
        print(f"{args.archive}: no such archive", file=sys.stderr)
        return 1
    try:
        runs = read_archive(args.archive)
    except ArchiveError as err:
        print(err, file=sys.stderr)
        return 1
    metrics = [m for m in args.metrics.split(",") if m]
    keys = [k for k in args.keys.split(",") if k]
    chosen = [r for r in runs if all(config_value(r.config, k) == v for k, v in wanted.items())]
    if not chosen:
        print(f"{args.archive}: no run matches {args.where}", file=sys.stderr)
        return 1
    print("\n\n".join(run_table(r, metrics, args.every, keys) for r in chosen))
    return 0


if __name__ == "__main__":
    sys.exit(main())
