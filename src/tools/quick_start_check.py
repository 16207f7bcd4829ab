"""The quick start's check (issue 24; docs/diomix.md, "Quick start on untuned seeds"), per seed, from a run archive.

    python src/tools/quick_start_check.py $ARCHIVE [--seeds 100-109] \
        [--target 0.9] [--within 300] [--last 3] [--mean 0.8] [--need 8]

A seed *holds* when one of its test phases reaches a win rate of ``--target`` within ``--within``
wall-clock seconds of the run's start (sacred's start_time to the phase's timestamp, both kept in
the archive: ``runs.archive.DATED_METRIC``) and the mean of its last ``--last`` test phases is
at least ``--mean``. The check holds when at least ``--need`` of the chosen seeds hold. Prints a
markdown table, one row per seed, then the verdict; a seed that is missing or whose phases carry
no timestamps (a resumed run's joined curve) counts as not holding, and is named.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from datetime import datetime
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import DATED_METRIC, ArchiveError, ArchivedRun, read_archive  # noqa: E402
from sweeps.plan import SweepError, parse_seeds  # noqa: E402

WON = "test_won_mean"
COLUMNS = ["seed", "first phase >= target", "wall at that phase", "best phase", "mean of last phases",
           "final return", "switch rate (last phases)", "option duration (last phases)", "holds"]


def phase_seconds(run: ArchivedRun) -> list[float] | None:
    """Seconds from the run's start to each test phase of DATED_METRIC, or None without timestamps."""
    stamps = run.metrics.get(DATED_METRIC, {}).get("timestamps")
    if not stamps:
        return None
    start = datetime.fromisoformat(run.start_time)
    return [(datetime.fromisoformat(s) - start).total_seconds() for s in stamps]


def last_mean(run: ArchivedRun, metric: str, last: int) -> float | None:
    values = run.metrics.get(metric, {}).get("values", [])
    return sum(values[-last:]) / len(values[-last:]) if values else None


def seed_row(run: ArchivedRun, args: argparse.Namespace) -> dict[str, str]:
    """One seed's row of the table; ``holds`` is "yes" or why not."""
    won = run.metrics.get(WON, {})
    steps, values = won.get("steps", []), won.get("values", [])
    dated = run.metrics.get(DATED_METRIC, {}).get("steps", [])
    seconds = phase_seconds(run)
    first = next((i for i, v in enumerate(values) if v >= args.target), None)
    wall = None
    if first is not None and seconds is not None and steps[first] in dated:
        wall = seconds[dated.index(steps[first])]
    mean = last_mean(run, WON, args.last)
    reasons = []
    if seconds is None:
        reasons.append("no timestamps")
    elif wall is None or wall > args.within:
        reasons.append(f"no phase >= {args.target:g} within {args.within:g} s")
    if mean is None or mean < args.mean:
        reasons.append(f"last-{args.last} mean < {args.mean:g}")
    return {"seed": str(run.config["seed"]),
            "first phase >= target": f"{steps[first] // 1000}k" if first is not None else "never",
            "wall at that phase": f"{int(wall // 60)} min {int(wall % 60):02d} s" if wall is not None else "-",
            "best phase": f"{max(values):.2f}" if values else "-",
            "mean of last phases": f"{mean:.2f}" if mean is not None else "-",
            "final return": _fmt(last_mean(run, "test_return_mean", 1), 1),
            "switch rate (last phases)": _fmt(last_mean(run, "test_option_switch_rate", args.last), 3),
            "option duration (last phases)": _fmt(last_mean(run, "test_option_duration_mean", args.last), 1),
            "holds": "yes" if not reasons else "no: " + "; ".join(reasons)}


def _fmt(value: float | None, decimals: int) -> str:
    return "-" if value is None else f"{value:.{decimals}f}"


def newest_per_seed(runs: list[ArchivedRun], seeds: list[int]) -> dict[int, ArchivedRun]:
    """The newest archived run (by start_time) of each chosen seed."""
    chosen: dict[int, ArchivedRun] = {}
    for run in sorted(runs, key=lambda r: r.start_time):
        if run.config.get("seed") in seeds:
            chosen[run.config["seed"]] = run
    return chosen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("archive", type=Path)
    parser.add_argument("--seeds", default="100-109")
    parser.add_argument("--target", type=float, default=0.9, help="win rate a test phase must reach")
    parser.add_argument("--within", type=float, default=300.0, help="wall-clock seconds from the run's start")
    parser.add_argument("--last", type=int, default=3, help="test phases the final mean is over")
    parser.add_argument("--mean", type=float, default=0.8, help="least mean win rate of the last phases")
    parser.add_argument("--need", type=int, default=8, help="seeds that must hold")
    args = parser.parse_args(argv)
    if args.last < 1:
        parser.error(f"--last must be at least 1, got {args.last}")
    try:
        seeds = parse_seeds(args.seeds)
        runs = newest_per_seed(read_archive(args.archive), seeds)
    except (SweepError, ArchiveError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rows = [seed_row(runs[seed], args) for seed in seeds if seed in runs]
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for row in rows:
        print("| " + " | ".join(row[c] for c in COLUMNS) + " |")
    missing = [seed for seed in seeds if seed not in runs]
    held = sum(row["holds"] == "yes" for row in rows)
    verdict = "holds" if held >= args.need else "does not hold"
    print(f"\n{held} of {len(seeds)} seeds hold (need {args.need}): the check {verdict}"
          + (f"; not in the archive: seeds {', '.join(map(str, missing))}" if missing else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
