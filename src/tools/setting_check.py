"""Does an env setting change a result? Apply a rule written before the runs to their archives.

    python src/tools/setting_check.py ARCHIVE [ARCHIVE ...] --key env_args.jaxmarl_version \
        --values 0.2.0,0.0.2 [--default 0.2.0] [--envs smax_2s3z] [--algs qmix,diomix_quick] \
        [--metric test_return_mean] [--last 3] [--seeds 0-2] [--resamples 10000]

Used for the paper-environments question (docs/reproduce.md, "Does the environment version
matter?"). The runs are grouped by (env, map, alg) and by the value of ``--key`` in their config
(dotted for env_args); a run whose config lacks the key ran before the key existed and is read
as ``--default``. A run's final value is the mean of its last ``--last`` test phases of
``--metric``; per group, the seeds' final values give a mean and its 95 % percentile bootstrap
interval (``--resamples`` draws of the seeds with replacement, a fixed generator, so the
verdict is reproducible).

The rule: the setting **matters** on a map when, for some alg, the intervals of two values do
not overlap. (A clear ranking of two algs that flips between values needs no rule of its own: if
each alg's intervals overlap across the values, no clear order can reverse.) Prints a markdown table, one row per
(map, alg, value), then one verdict line per map and an overall one. A chosen seed missing from
a group is an error naming the group (exit status 2): a verdict on fewer seeds than the rule
names is not the rule's.
"""
from __future__ import annotations

import argparse
import itertools
import runpy
import sys
from pathlib import Path
from typing import Any

import numpy as np

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import ArchiveError  # noqa: E402
from runs.names import env_label  # noqa: E402
from sweeps.plan import SweepError, parse_seeds  # noqa: E402
from tools.collect import Record, archived_records, latest_per_seed  # noqa: E402

COLUMNS = ["map", "alg", "value", "seeds", "final per seed", "mean", "95 % interval"]


class CheckError(ValueError):
    """Archives the rule cannot be applied to (names the group and what is missing)."""


def bootstrap_interval(values: np.ndarray, resamples: int, seed: int = 0) -> tuple[float, float]:
    """95 % percentile bootstrap interval of the mean of ``values`` [n]: the 2.5th and 97.5th
    percentiles of the means of ``resamples`` draws of n values with replacement."""
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(resamples, len(values)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def disjoint(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """True when the closed intervals ``a`` and ``b`` share no point."""
    return a[1] < b[0] or b[1] < a[0]


def group_finals(records: list[Record], key: str, default: Any, metric: str, last: int,
                 seeds: list[int]) -> dict[tuple[str, str, str], dict[int, float]]:
    """``{(map, alg, value): {seed: final value}}`` over the chosen seeds, the newest run of each."""
    groups: dict[tuple[str, str, str], dict[int, float]] = {}
    for record in latest_per_seed(records, [key]):
        seed = record.config["seed"]
        values = record.metrics.get(metric, {}).get("values", [])
        if seed not in seeds or not values:
            continue
        label = record.identity[2] or env_label(record.config)
        value = str(record.flat_config.get(key, default))
        groups.setdefault((label, record.config["name"], value), {})[seed] = float(np.mean(values[-last:]))
    return groups


def apply_rule(groups: dict[tuple[str, str, str], dict[int, float]], values: list[str], seeds: list[int],
               resamples: int) -> tuple[list[dict[str, str]], dict[str, list[str]]]:
    """The table rows and, per map, the reasons the setting matters there (empty: it does not).
    Raises CheckError when a (map, alg) lacks a value or a group lacks a chosen seed."""
    intervals: dict[tuple[str, str, str], tuple[float, float]] = {}
    rows = []
    cells = sorted({(m, a) for m, a, _ in groups})
    for (label, alg), value in itertools.product(cells, values):
        finals = groups.get((label, alg, value), {})
        missing = [s for s in seeds if s not in finals]
        if missing:
            raise CheckError(f"{alg} on {label} with {value}: no run of seeds {', '.join(map(str, missing))}")
        series = np.array([finals[s] for s in seeds])
        intervals[label, alg, value] = interval = bootstrap_interval(series, resamples)
        rows.append({"map": label, "alg": alg, "value": value, "seeds": str(len(seeds)),
                     "final per seed": ", ".join(f"{v:.2f}" for v in series), "mean": f"{series.mean():.2f}",
                     "95 % interval": f"[{interval[0]:.2f}, {interval[1]:.2f}]"})
    reasons: dict[str, list[str]] = {label: [] for label, _ in cells}
    for (label, alg), (v1, v2) in itertools.product(cells, itertools.combinations(values, 2)):
        if disjoint(intervals[label, alg, v1], intervals[label, alg, v2]):
            reasons[label].append(f"{alg}: the intervals under {v1} and {v2} do not overlap")
    return rows, reasons


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("archives", type=Path, nargs="+")
    parser.add_argument("--key", required=True, help="the config key compared (dotted for env_args)")
    parser.add_argument("--values", required=True, help="comma-separated values of --key, as the configs write them")
    parser.add_argument("--default", default=None, help="the value of a run whose config lacks --key")
    parser.add_argument("--envs", default="", help="comma-separated env labels (default: all)")
    parser.add_argument("--algs", default="", help="comma-separated alg names (default: all)")
    parser.add_argument("--metric", default="test_return_mean")
    parser.add_argument("--last", type=int, default=3, help="test phases a run's final value is the mean of")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--resamples", type=int, default=10000)
    args = parser.parse_args(argv)
    if args.last < 1 or args.resamples < 1:
        parser.error("--last and --resamples must be at least 1")
    values = args.values.split(",")
    if len(values) < 2:
        parser.error(f"--values needs at least two values, got {args.values!r}")
    envs, algs = set(filter(None, args.envs.split(","))), set(filter(None, args.algs.split(",")))
    try:
        seeds = parse_seeds(args.seeds)
        records = [r for path in args.archives for r in archived_records(path)
                   if (not envs or env_label(r.config) in envs) and (not algs or r.config["name"] in algs)]
        groups = group_finals(records, args.key, args.default, args.metric, args.last, seeds)
        if not groups:
            raise CheckError(f"no archived run of {args.metric} in {', '.join(map(str, args.archives))} "
                             "matches --envs, --algs and --seeds")
        rows, reasons = apply_rule(groups, values, seeds, args.resamples)
    except (SweepError, ArchiveError, CheckError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{args.metric}, mean of the last {args.last} test phases; key {args.key}\n")
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for row in rows:
        print("| " + " | ".join(row[c] for c in COLUMNS) + " |")
    print()
    for label, why in reasons.items():
        print(f"{label}: {'matters: ' + '; '.join(why) if why else 'does not matter'}")
    matters = [label for label, why in reasons.items() if why]
    print(f"verdict: {args.key} {'matters on ' + ', '.join(matters) if matters else 'does not matter'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
