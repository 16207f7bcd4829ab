"""Apply the option study's winner rule (docs/diomix.md, "The option study") to its archives.

    python src/tools/option_study.py docs/results/option_study_2s3z.json docs/results/option_study_tag.json \
        [--seeds 0-2] [--band 0.01,0.5] [--tie 0.02] [--last 3]

The archives, one per map, hold the runs of the study's sweeps (config/sweeps/option_study_2s3z.yaml,
option_study_tag.yaml), written by ``collect.py --archive``.

Per map and cell (kappa, beta_lambda, option_target): the median over the chosen seeds of each
run's final return, win rate, switch rate, mean option duration and action JSD between options
(a run's final value: the mean of its last ``--last`` test phases). The rule, as written before
the study ran: a cell qualifies when its median switch rate lies in ``--band`` on every map; its
score is the mean over maps of its median return divided by the best median return of any
``option_target: stored`` cell on that map; the winner is the qualifying stored cell with the
highest score, unless a qualifying stored cell within ``--tie`` of it has a larger
beta_lambda / kappa, which then wins (the largest such). With no qualifying cell the highest
score wins, and the output says the options do not switch. Cells with ``option_target: greedy``
are scored against the same best returns and printed beside, never picked here.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path
from typing import Any

runpy.run_path(str(Path(__file__).resolve().parents[1] / "bootstrap.py"))  # src/ importable: src/bootstrap.py

from runs.archive import ArchiveError  # noqa: E402
from sweeps.plan import SweepError, parse_seeds  # noqa: E402
from tools.collect import Record, archived_records, latest_per_seed, summarise  # noqa: E402

CELL_KEYS = ["kappa", "beta_lambda", "option_target"]
METRICS = {"test_return": "test_return_mean", "test_won": "test_won_mean", "switch": "test_option_switch_rate",
           "duration": "test_option_duration_mean", "jsd": "test_option_action_jsd_mean"}


class StudyError(ValueError):
    """Archives the rule cannot be applied to (names what is missing)."""


def cell_rows(records: list[Record], last: int) -> dict[tuple, dict[str, dict[str, Any]]]:
    """``{cell: {map: summary row}}`` from the records of every map."""
    cells: dict[tuple, dict[str, dict[str, Any]]] = {}
    for row in summarise(latest_per_seed(records, CELL_KEYS), CELL_KEYS, METRICS, last):
        cell = tuple(row[k] for k in CELL_KEYS)
        cells.setdefault(cell, {})[row["map"] or row["env"]] = row
    return cells


def strength(cell: tuple) -> float:
    """beta_lambda / kappa: how hard the regulariser pulls toward long options."""
    kappa, beta_lambda, _ = cell
    return float(beta_lambda) / float(kappa)


def apply_rule(cells: dict[tuple, dict[str, dict[str, Any]]], band: tuple[float, float],
               tie: float) -> tuple[dict[tuple, float], dict[tuple, bool], tuple, bool]:
    """Scores and qualification of every cell, the winner, and whether it qualified."""
    maps = sorted({m for per_map in cells.values() for m in per_map})
    stored = [c for c in cells if c[2] == "stored"]
    if not stored:
        raise StudyError("no option_target=stored cell: the rule picks among those")
    for cell, per_map in cells.items():
        if set(per_map) != set(maps):
            raise StudyError(f"cell {cell} has runs on {sorted(per_map)}, not on every map {maps}")
    best = {m: max(cells[c][m]["test_return_median"] for c in stored) for m in maps}
    for m, value in best.items():
        if not value > 0:
            raise StudyError(f"map {m}: the best median return is {value}, the normalised return needs it positive")
    scores = {c: sum(cells[c][m]["test_return_median"] / best[m] for m in maps) / len(maps) for c in cells}
    qualifies = {c: all(band[0] <= cells[c][m]["switch_median"] <= band[1] for m in maps) for c in cells}
    pool = [c for c in stored if qualifies[c]] or stored
    top = max(pool, key=lambda c: scores[c])
    stronger = [c for c in pool if scores[c] >= scores[top] - tie and strength(c) > strength(top)]
    winner = max(stronger, key=strength) if stronger else top
    return scores, qualifies, winner, qualifies[winner]


def report(cells: dict[tuple, dict[str, dict[str, Any]]], scores: dict[tuple, float], qualifies: dict[tuple, bool],
           winner: tuple, qualified: bool) -> str:
    """The Markdown table of every cell (best score first) and the verdict."""
    maps = sorted({m for per_map in cells.values() for m in per_map})
    header = ["kappa", "beta_lambda", "option_target", "seeds"]
    for m in maps:
        header += [f"{m} return", f"{m} win", f"{m} switch", f"{m} duration", f"{m} JSD"]
    header += ["score", "qualifies"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for cell in sorted(cells, key=lambda c: -scores[c]):
        seeds = sorted({cells[cell][m]["seeds"] for m in maps})
        row = [str(v) for v in cell] + ["/".join(str(s) for s in seeds)]
        for m in maps:
            r = cells[cell][m]
            row += [_fmt(r["test_return_median"], 2), _fmt(r["test_won_median"], 2), _fmt(r["switch_median"], 3),
                    _fmt(r["duration_median"], 1), _fmt(r["jsd_median"], 2)]
        row += [f"{scores[cell]:.3f}", "yes" if qualifies[cell] else "no"]
        lines.append("| " + " | ".join(row) + " |")
    kappa, beta_lambda, _ = winner
    verdict = f"winner: kappa {kappa}, beta_lambda {beta_lambda} (score {scores[winner]:.3f})"
    if not qualified:
        verdict += "; no cell qualifies: the options do not switch within episodes on every map"
    return "\n".join(lines) + "\n\n" + verdict


def _fmt(value: Any, decimals: int) -> str:
    return "-" if value == "" else f"{value:.{decimals}f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("archives", type=Path, nargs="+")
    parser.add_argument("--seeds", default="0-2", help="the seeds that count (the tuning seeds)")
    parser.add_argument("--band", default="0.01,0.5", help="LOW,HIGH of the median switch rate that qualifies")
    parser.add_argument("--tie", type=float, default=0.02)
    parser.add_argument("--last", type=int, default=3)
    args = parser.parse_args(argv)
    try:
        seeds = set(parse_seeds(args.seeds))
        low, high = (float(v) for v in args.band.split(","))
        records = [r for path in args.archives for r in archived_records(path) if r.config["seed"] in seeds]
        if not records:
            raise StudyError(f"no archived run of seeds {args.seeds} in {', '.join(map(str, args.archives))}")
        cells = cell_rows(records, args.last)
        print(report(cells, *apply_rule(cells, (low, high), args.tie)))
    except (ArchiveError, SweepError, StudyError, ValueError) as err:
        print(f"option_study.py: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
